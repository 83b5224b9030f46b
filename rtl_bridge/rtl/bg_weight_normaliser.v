// Weight normaliser, multiply half: w_k <- min((w_k * r + 2^14) >> 15, 65535), with r = floor(2^30 / sum)
// from the reciprocal divider (r saturated to 2^20 - 1 when sum <= 2^10).
module bg_weight_normaliser #(
    parameter K = 3
) (
    input  wire [16*K-1:0] wu,
    input  wire [19:0]     rcp,
    output reg  [16*K-1:0] wn
);
    reg [36:0] p;
    reg [21:0] t;
    integer k;
    always @* begin
        p = 37'd0;
        t = 22'd0;
        for (k = 0; k < K; k = k + 1) begin
            p = {21'd0, wu[16*k +: 16]} * {17'd0, rcp} + 37'd16384;
            t = p[36:15];
            wn[16*k +: 16] = (t > 22'd65535) ? 16'hFFFF : t[15:0];
        end
    end
    wire unused_p = ^p[14:0];
endmodule
