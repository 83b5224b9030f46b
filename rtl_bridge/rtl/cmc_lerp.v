// Interpolator arithmetic (eqs. 12-17): y = (f*a + (256-f)*b + 128) >> 8, f in Q.8 (0..255), computed as the
// identical (256*b + f*(a-b) + 128) >> 8: one signed multiply instead of two, for the clock.
module cmc_lerp (
    input  wire [7:0]  f,
    input  wire [15:0] a,
    input  wire [15:0] b,
    output wire [15:0] y
);
    wire signed [16:0] dab = $signed({1'b0, a}) - $signed({1'b0, b});
    wire signed [25:0] p   = $signed({1'b0, f}) * dab;               // |f (a - b)| < 2^24
    // verilator lint_off UNUSEDSIGNAL
    wire signed [25:0] s   = $signed({2'b0, b, 8'd0}) + p + 26'sd128; // in 0 .. 256*65535 + 128; low byte dropped
    // verilator lint_on UNUSEDSIGNAL
    assign y = s[23:8];
endmodule
