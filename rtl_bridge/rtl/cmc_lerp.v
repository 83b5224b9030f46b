// Interpolator arithmetic (eqs. 12-17): y = (f*a + (256-f)*b + 128) >> 8, f in Q.8 (0..255).
module cmc_lerp (
    input  wire [7:0]  f,
    input  wire [15:0] a,
    input  wire [15:0] b,
    output wire [15:0] y
);
    wire [8:0]  g  = 9'd256 - {1'b0, f};
    wire [23:0] pa = {16'd0, f} * {8'd0, a};
    wire [23:0] pb = {15'd0, g} * {8'd0, b};
    // verilator lint_off UNUSEDSIGNAL
    wire [23:0] s  = pa + pb + 24'd128;   // <= 256*65535 + 128 < 2^24; the low byte is dropped by the shift
    // verilator lint_on UNUSEDSIGNAL
    assign y = s[23:8];
endmodule
