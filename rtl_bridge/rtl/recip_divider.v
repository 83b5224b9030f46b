// Exact pipelined divider by reciprocal: quo = floor(num / den) with num = num_hi * 2^NUM_SH, LAT = 13 clocks,
// one result per clock. Bit-exact with the restoring division it replaces (floor), for every input that meets
// the precondition (checked by the caller, which muxes a saturated value otherwise): den >= 1 and num < den * 2^Q,
// Q <= 20.
//
// Steps (docs/rtl.md, "The dividers"): normalise den to dn = den * 2^(DW-1-p) (p: its leading one), so that
// d = dn / 2^DW is in [1/2, 1); look up r0 ~ 1/d (TB = 10 index bits after the leading one, F0 = 12 fraction
// bits, the reciprocal of the interval's midpoint); one Newton step r1 = r0 (2 - d r0), exact in integers and
// floored once (F1 = 22 fraction bits), so that r1 <= 1/d; q0 = floor(num r1 / 2^(F1+1+p)) <= num / den; then one
// correction: q = q0 + (num - q0 den >= den). The Newton step's relative error is below 2^-21, so q0 is q or q - 1
// (checked in tests/test_rtl_divider.py for every divisor of the background generator's two dividers and for
// random operands).
module recip_divider #(
    parameter NUM_W  = 16,   // bits of num_hi
    parameter NUM_SH = 15,   // num = num_hi << NUM_SH (known zero low bits: no multiplier for them)
    parameter DEN_W  = 16,   // bits of den (11 .. 20)
    parameter Q      = 15    // quotient bits (<= 20)
) (
    input  wire             clk,
    input  wire [NUM_W-1:0] num_hi,
    input  wire [DEN_W-1:0] den,
    output reg  [Q-1:0]     quo
);
    localparam TB = 10;                        // table index bits
    localparam F0 = 12;                        // fraction bits of r0 (r0 < 2: F0 + 1 bits)
    localparam F1 = 22;                        // fraction bits of r1 (r1 < 2: F1 + 1 bits)
    localparam DW = DEN_W;
    localparam PW = 5;                         // bits of p (DW <= 32)
    localparam EW = DW + F0 + 1;               // d * r0, about 2^(DW+F0)
    localparam DLW = DW + F0 - TB + 2;         // signed delta = 2^(DW+F0) - d * r0, |delta| < 2^(DW+F0-TB)
    localparam RDW = DLW + F0 + 2;             // signed r0 * delta
    localparam R1W = F1 + 1;
    localparam NW  = NUM_W + NUM_SH;           // bits of num
    localparam PRW = NUM_W + R1W;              // num_hi * r1
    localparam FW  = PRW + NUM_SH;             // num * r1
    localparam RMW = NW + 1;                   // num - q0 * den (>= 0), one spare bit
    localparam XW  = ((RMW > Q + DW) ? RMW : Q + DW) + 1;
    localparam [PW-1:0] DW1 = DW - 1;

    // the reciprocal table: r0[i] = round(2^(F0+TB+2) / (2^(TB+1) + 2i + 1)), a ROM (one block RAM)
    reg [F0:0] rom [0:(1<<TB)-1];
    integer i;
    integer entry;
    initial begin
        for (i = 0; i < (1 << TB); i = i + 1) begin
            entry = ((1 << (F0 + TB + 2)) + ((1 << TB) + i)) / ((1 << (TB + 1)) + 2 * i + 1);
            rom[i] = entry[F0:0];
        end
    end

    function [PW-1:0] leading_one;
        input [DW-1:0] x;
        integer b;
        begin
            leading_one = {PW{1'b0}};
            for (b = 0; b < DW; b = b + 1)
                if (x[b]) leading_one = b[PW-1:0];
        end
    endfunction

    // s1: the divisor's leading one
    reg [NUM_W-1:0] n1;
    reg [DW-1:0]    d1;
    reg [PW-1:0]    p1;
    always @(posedge clk) begin
        n1 <= num_hi;
        d1 <= den;
        p1 <= leading_one(den);
    end
    // s2: normalised divisor
    reg [NUM_W-1:0] n2;
    reg [DW-1:0]    d2, dn2;
    reg [PW-1:0]    p2;
    always @(posedge clk) begin
        n2  <= n1;
        d2  <= d1;
        p2  <= p1;
        dn2 <= d1 << (DW1 - p1);
    end
    // s3: table read; s3b: its output registered (the block RAM's output is slow)
    reg [NUM_W-1:0] n3, n3b;
    reg [DW-1:0]    d3, dn3, d3b, dn3b;
    reg [PW-1:0]    p3, p3b;
    reg [F0:0]      r03, r03b;
    always @(posedge clk) begin
        n3   <= n2;
        d3   <= d2;
        p3   <= p2;
        dn3  <= dn2;
        r03  <= rom[dn2[DW-2 -: TB]];
        n3b  <= n3;
        d3b  <= d3;
        p3b  <= p3;
        dn3b <= dn3;
        r03b <= r03;
    end
    // s4: d * r0
    reg [NUM_W-1:0] n4;
    reg [DW-1:0]    d4;
    reg [PW-1:0]    p4;
    reg [F0:0]      r04;
    reg [EW-1:0]    e4;
    always @(posedge clk) begin
        n4  <= n3b;
        d4  <= d3b;
        p4  <= p3b;
        r04 <= r03b;
        e4  <= {{(EW-DW){1'b0}}, dn3b} * {{(EW-F0-1){1'b0}}, r03b};
    end
    // s5: delta = 2^(DW+F0) - d * r0
    reg [NUM_W-1:0]       n5;
    reg [DW-1:0]          d5;
    reg [PW-1:0]          p5;
    reg [F0:0]            r05;
    reg signed [DLW-1:0]  dl5;
    localparam [EW:0] ONE = {2'b01, {(DW+F0){1'b0}}};   // 2^(DW+F0)
    wire signed [EW:0] dl_full = $signed(ONE) - $signed({1'b0, e4});
    always @(posedge clk) begin
        n5  <= n4;
        d5  <= d4;
        p5  <= p4;
        r05 <= r04;
        dl5 <= dl_full[DLW-1:0];
    end
    // s6: r0 * delta
    reg [NUM_W-1:0]      n6;
    reg [DW-1:0]         d6;
    reg [PW-1:0]         p6;
    reg [F0:0]           r06;
    reg signed [RDW-1:0] rd6;
    always @(posedge clk) begin
        n6  <= n5;
        d6  <= d5;
        p6  <= p5;
        r06 <= r05;
        rd6 <= $signed({{(RDW-F0-1){1'b0}}, r05}) * $signed({{(RDW-DLW){dl5[DLW-1]}}, dl5});
    end
    // s7: r1 = r0 + r0 * delta / 2^(DW+F0), floored (arithmetic shift)
    reg [NUM_W-1:0] n7;
    reg [DW-1:0]    d7;
    reg [PW-1:0]    p7;
    reg [R1W-1:0]   r17;
    wire signed [RDW-1:0] rd_sh = rd6 >>> (DW + 2 * F0 - F1);
    wire [R1W-1:0] r0_up = {r06, {(F1-F0){1'b0}}};
    always @(posedge clk) begin
        n7  <= n6;
        d7  <= d6;
        p7  <= p6;
        r17 <= r0_up + rd_sh[R1W-1:0];
    end
    // s8: num_hi * r1
    reg [DW-1:0]  d8;
    reg [PW-1:0]  p8;
    reg [NUM_W-1:0] n8;
    reg [PRW-1:0] pr8;
    always @(posedge clk) begin
        n8  <= n7;
        d8  <= d7;
        p8  <= p7;
        pr8 <= {{R1W{1'b0}}, n7} * {{NUM_W{1'b0}}, r17};
    end
    // s9: q0 = num * r1 / 2^(F1+1+p)
    reg [NUM_W-1:0] n9;
    reg [DW-1:0]    d9;
    reg [Q-1:0]     q09;
    wire [FW-1:0] full = {pr8, {NUM_SH{1'b0}}};
    wire [FW-1:0] q0_full = full >> (F1 + 1 + p8);
    always @(posedge clk) begin
        n9  <= n8;
        d9  <= d8;
        q09 <= q0_full[Q-1:0];
    end
    // s10: q0 * den
    reg [NUM_W-1:0]  n10;
    reg [DW-1:0]     d10;
    reg [Q-1:0]      q010;
    reg [Q+DW-1:0]   qd10;
    always @(posedge clk) begin
        n10  <= n9;
        d10  <= d9;
        q010 <= q09;
        qd10 <= {{DW{1'b0}}, q09} * {{Q{1'b0}}, d9};
    end
    // s11: remainder num - q0 * den
    reg [DW-1:0]  d11;
    reg [Q-1:0]   q011;
    reg [RMW-1:0] rm11;
    wire [XW-1:0] num_x = {{(XW-NW){1'b0}}, n10, {NUM_SH{1'b0}}};
    wire [XW-1:0] qd_x  = {{(XW-Q-DW){1'b0}}, qd10};
    wire [XW-1:0] rm_x  = num_x - qd_x;
    always @(posedge clk) begin
        d11  <= d10;
        q011 <= q010;
        rm11 <= rm_x[RMW-1:0];
    end
    // s12: the correction
    always @(posedge clk) quo <= q011 + {{(Q-1){1'b0}}, (rm11 >= {{(RMW-DW){1'b0}}, d11})};
    wire unused = ^{full[NUM_SH-1:0], q0_full[FW-1:Q], dl_full[EW:DLW], rd_sh[RDW-1:R1W],
                    rm_x[XW-1:RMW], entry[31:F0+1]};
endmodule
