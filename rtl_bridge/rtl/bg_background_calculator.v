// Background calculator (eq. 8): B = min((sum_k w_k m_k + 2^14) >> 15, 65535), Q8.8.
// Pipelined for the clock: the products are registered, so bg belongs to the inputs of 1 clock before.
module bg_background_calculator #(
    parameter K = 3
) (
    input  wire            clk,
    input  wire [16*K-1:0] wn,
    input  wire [16*K-1:0] m,
    output wire [15:0]     bg
);
    reg [32*K-1:0] prod;
    reg [35:0] acc;
    integer k;
    integer kp;
    always @(posedge clk) begin
        for (kp = 0; kp < K; kp = kp + 1)
            prod[32*kp +: 32] <= {16'd0, wn[16*kp +: 16]} * {16'd0, m[16*kp +: 16]};
    end
    always @* begin
        acc = 36'd16384;
        for (k = 0; k < K; k = k + 1)
            acc = acc + {4'd0, prod[32*k +: 32]};
    end
    wire [20:0] b = acc[35:15];
    assign bg = (b > 21'd65535) ? 16'hFFFF : b[15:0];
    wire unused_acc = ^acc[14:0];
endmodule
