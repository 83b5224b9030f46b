// Background subtractor (eq. 9): BW = |X - B| > T, all in Q8.8; pad positions and the init frame give 0.
module of_background_subtractor (
    input  wire [7:0]  x,
    input  wire [15:0] bg,
    input  wire [15:0] t,
    input  wire        enable,
    output wire        bw
);
    wire [16:0] d  = {1'b0, x, 8'd0} - {1'b0, bg};
    wire [15:0] ad = d[16] ? 16'd0 - d[15:0] : d[15:0];
    assign bw = enable && (ad > t);
endmodule
