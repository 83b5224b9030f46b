// Mean calculator (eq. 3): m' = m + round(alpha_k (xs - m)), alpha_k Q1.15, round half up (arithmetic shift).
module bg_mean_calculator (
    input  wire [15:0] m,        // Q8.8
    input  wire [16:0] d,        // xs - m, signed
    input  wire [15:0] alpha,    // Q1.15, <= 32768
    output wire [15:0] m_new
);
    wire signed [33:0] prod = $signed({1'b0, alpha}) * $signed({d[16], d});
`ifdef UAVTB_FAULT_MEAN_TRUNCATE
    // deliberate fault (CoreConfig.defines, for the RTL/software comparison's tests): truncate, no rounding
    wire signed [33:0] rnd  = prod;
`else
    wire signed [33:0] rnd  = prod + 34'sd16384;
`endif
    wire signed [18:0] inc  = rnd[33:15];
    wire signed [18:0] sum  = $signed({3'd0, m}) + inc;
    assign m_new = sum[15:0];      // lies between m and xs: no saturation needed
    wire unused_bits = ^{rnd[14:0], sum[18:16]};
endmodule
