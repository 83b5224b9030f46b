// Variance calculator (eq. 4) with the old mean: dd = min((xs - m)^2 >> 12 (rounded), 65535) in Q12.4;
// v' = max(v + round(alpha_k (dd - v)), min_var).
// Pipelined for the clock: v_new belongs to the inputs of 2 clocks before (stage 1: dd - v; stage 2: the product;
// then the rounding, the sum and the floor, combinational). min_var is a static register.
module bg_variance_calculator (
    input  wire        clk,
    input  wire [15:0] v,        // Q12.4
    input  wire [31:0] sq,       // (xs - m)^2, Q16.16
    input  wire [15:0] alpha,    // Q1.15
    input  wire [15:0] min_var,  // Q12.4
    output wire [15:0] v_new
);
    wire [32:0] sqr = {1'b0, sq} + 33'd2048;
    wire [20:0] dd_full = sqr[32:12];
    wire [15:0] dd = (dd_full > 21'd65535) ? 16'hFFFF : dd_full[15:0];
    wire signed [16:0] delta_c = $signed({1'b0, dd}) - $signed({1'b0, v});
    reg  signed [16:0] delta;
    reg  [15:0]        alpha_1;
    reg  [15:0]        v_1;
    reg  signed [33:0] prod;
    reg  [15:0]        v_2;
    always @(posedge clk) begin
        delta   <= delta_c;
        alpha_1 <= alpha;
        v_1     <= v;
        prod    <= $signed({1'b0, alpha_1}) * $signed({delta[16], delta});
        v_2     <= v_1;
    end
    wire signed [33:0] rnd  = prod + 34'sd16384;
    wire signed [18:0] inc  = rnd[33:15];
    wire signed [18:0] sum  = $signed({3'd0, v_2}) + inc;
    wire [15:0] vn = sum[15:0];    // lies between v and dd
    assign v_new = (vn < min_var) ? min_var : vn;
    wire unused_bits = ^{sqr[11:0], rnd[14:0], sum[18:16]};
endmodule
