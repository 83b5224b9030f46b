// Decomposition unit (paper Fig. 7, eqs. 10-11). d: background shift, signed Q15.8 pixels.
// Sampling offset p = -d; I = ceil(p) = -floor(d); f = I - p = d mod 1, in Q.8 (0..255). Bypass forces f = 0.
module cmc_decomposition_unit (
    input  wire signed [23:0] d,
    input  wire               bypass,
    output wire signed [17:0] i_part,
    output wire [7:0]         f_part
);
    wire signed [17:0] fl = {{2{d[23]}}, d[23:8]};   // floor(d / 256)
    assign i_part = -fl;
    assign f_part = bypass ? 8'd0 : d[7:0];
endmodule
