// Interpolator arithmetic (eqs. 12-17): y = (f*a + (256-f)*b + 128) >> 8, f in Q.8 (0..255), computed as the
// identical (256*b + f*(a-b) + 128) >> 8 with one signed multiply. Pipelined for the clock, free-running: the
// caller registers dab = a - b (17-bit signed) and b; this block registers the product f*dab (with b), then the
// sum (y, or b itself when bypass is set). y belongs to the dab and b of 2 clocks before.
module cmc_lerp (
    input  wire               clk,
    input  wire [7:0]         f,
    input  wire               bypass,
    input  wire signed [16:0] dab,
    input  wire [15:0]        b,
    output reg  [15:0]        y
);
    reg signed [25:0] p;                                  // |f (a - b)| < 2^24
    reg        [15:0] b1;
    always @(posedge clk) begin
        p  <= $signed({1'b0, f}) * dab;
        b1 <= b;
    end
    // verilator lint_off UNUSEDSIGNAL
    wire signed [25:0] s = $signed({2'b0, b1, 8'd0}) + p + 26'sd128; // in 0 .. 256*65535 + 128; low byte dropped
    // verilator lint_on UNUSEDSIGNAL
    always @(posedge clk) y <= bypass ? b1 : s[23:8];
endmodule
