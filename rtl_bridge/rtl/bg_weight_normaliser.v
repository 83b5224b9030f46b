// Weight normaliser, multiply half: w_k <- min((w_k * r + 2^14) >> 15, 65535), with r = floor(2^30 / sum)
// from the reciprocal divider (r saturated to 2^20 - 1 when sum <= 2^10).
// Pipelined for the clock: wn belongs to the inputs of 2 clocks before (the products, then the rounding and the
// saturation, both registered).
module bg_weight_normaliser #(
    parameter K = 3
) (
    input  wire            clk,
    input  wire [16*K-1:0] wu,
    input  wire [19:0]     rcp,
    output reg  [16*K-1:0] wn
);
    reg [36*K-1:0] prod;
    reg [36:0] p;
    reg [16*K-1:0] wn_c;
    reg [21:0] t;
    integer k;
    integer kp;
    always @(posedge clk) begin
        for (kp = 0; kp < K; kp = kp + 1)
            prod[36*kp +: 36] <= {20'd0, wu[16*kp +: 16]} * {16'd0, rcp};
    end
    always @* begin
        p = 37'd0;
        t = 22'd0;
        for (k = 0; k < K; k = k + 1) begin
            p = {1'b0, prod[36*k +: 36]} + 37'd16384;
            t = p[36:15];
            wn_c[16*k +: 16] = (t > 22'd65535) ? 16'hFFFF : t[15:0];
        end
    end
    always @(posedge clk) wn <= wn_c;
    wire unused_p = ^p[14:0];
endmodule
