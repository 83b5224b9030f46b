// GMM based background generator (paper Fig. 8): weight calculator and match check in parallel (G1); then the two
// pipelined reciprocal dividers (recip_divider) (alpha_k = alpha_w / w_best, eq. 5, and the normaliser's reciprocal 2^30 / sum w); then the
// mean calculator, variance calculator and weight normaliser (G2); then the background calculator (G3). The shift
// registers (delay_line) carry the pixel's parameters past the dividers. One pixel per clock, fixed latency.
// init: the first frame after reset writes the initial model (w = (1, 0, ..), m = X, s^2 = s0^2) and no foreground.
module bg_generator #(
    parameter K = 3
) (
    input  wire            clk,
    input  wire            rst,
    input  wire            init,
    input  wire [15:0]     aw,
    input  wire [15:0]     w0,
    input  wire [15:0]     s0,
    input  wire [15:0]     min_var,
    input  wire [7:0]      d2,
    input  wire            in_valid,
    input  wire [15:0]     in_c,
    input  wire [15:0]     in_r,
    input  wire            in_real,
    input  wire [7:0]      in_x,
    input  wire [48*K-1:0] in_model,
    output reg             out_valid,
    output reg  [15:0]     out_c,
    output reg  [15:0]     out_r,
    output reg             out_real,
    output reg  [7:0]      out_x,
    output reg  [15:0]     out_bg,
    output reg             wr_en,
    output reg  [48*K-1:0] wr_data
);
    localparam AQ = 15;        // alpha divider quotient bits
    localparam NQ = 20;        // normaliser reciprocal quotient bits
    localparam DLAT = 13;      // latency of both dividers (recip_divider)
    localparam MW = 48 * K;

    // ---- G0: input registers ----
    reg            g0_valid;
    reg  [15:0]    g0_c;
    reg  [15:0]    g0_r;
    reg            g0_real;
    reg  [7:0]     g0_x;
    reg  [MW-1:0]  g0_model;
    always @(posedge clk) begin
        if (rst) g0_valid <= 1'b0;
        else g0_valid <= in_valid;
        g0_c     <= in_c;
        g0_r     <= in_r;
        g0_real  <= in_real;
        g0_x     <= in_x;
        g0_model <= in_model;
    end

    // ---- G1: weight calculator + match (pipelined, WLAT clocks); the side data waits beside it ----
    localparam WLAT = 4;
    wire [16*K-1:0] g1_wu;
    wire [16*K-1:0] g1_m;
    wire [16*K-1:0] g1_v;
    wire            g1_matched;
    wire [2:0]      g1_best;
    wire [15:0]     g1_wbest;
    wire [16:0]     g1_d;
    wire [31:0]     g1_sq;
    wire [19:0]     g1_sum;
    bg_weight_calculator #(.K(K)) u_weight_calculator (
        .clk(clk), .model(g0_model), .xs({g0_x, 8'd0}), .aw(aw), .w0(w0), .s0(s0), .d2(d2),
        .wu(g1_wu), .mo(g1_m), .vo(g1_v), .matched(g1_matched), .best(g1_best), .w_best(g1_wbest),
        .d_best(g1_d), .sq_best(g1_sq), .wsum(g1_sum));
    wire            g1_valid;
    wire [15:0]     g1_c;
    wire [15:0]     g1_r;
    wire            g1_real;
    wire [7:0]      g1_x;
    delay_line #(.WIDTH(16 + 16 + 1 + 8), .DEPTH(WLAT)) u_g1_side (.clk(clk), .rst(rst),
        .d({g0_c, g0_r, g0_real, g0_x}), .q({g1_c, g1_r, g1_real, g1_x}));
    delay_line #(.WIDTH(1), .DEPTH(WLAT), .RESET(1)) u_g1_valid (.clk(clk), .rst(rst), .d(g0_valid),
        .q(g1_valid));

    // ---- dividers (launched from G1) ----
    wire [AQ-1:0] alpha_q;
    recip_divider #(.NUM_W(16), .NUM_SH(15), .DEN_W(16), .Q(AQ)) u_alpha_divider (
        .clk(clk), .num_hi(aw[15:0]), .den(g1_wbest), .quo(alpha_q));
    wire [NQ-1:0] rcp_q;
    recip_divider #(.NUM_W(1), .NUM_SH(30), .DEN_W(20), .Q(NQ)) u_norm_divider (
        .clk(clk), .num_hi(1'b1), .den(g1_sum), .quo(rcp_q));
    wire alpha_one = (g1_wbest <= aw);          // alpha_k = 1 (eq. 5 clamp), also for w = 0
    wire rcp_sat   = (g1_sum <= 20'd1024);       // 2^30 / sum would not fit 20 bits
    wire [AQ-1:0] alpha_qd = alpha_q;          // both dividers have the same latency
    // payload A: what the G2 arithmetic reads, beside the divider outputs (DLAT clocks); payload B: what the G2
    // write-back reads, DLAT + G2LAT clocks (G2LAT: the G2 arithmetic's latency, below)
    localparam G2LAT = 3;
    localparam PA = 3 * 16 * K + 3 + 17 + 32 + 1 + 1;
    localparam PB = 16 + 16 + 1 + 8 + 2 * 16 * K + 1 + 3;
    wire [PA-1:0] pa;
    wire [PB-1:0] pb;
    delay_line #(.WIDTH(PA), .DEPTH(DLAT)) u_payload_a (.clk(clk), .rst(rst),
        .d({g1_wu, g1_m, g1_v, g1_best, g1_d, g1_sq, alpha_one, rcp_sat}), .q(pa));
    delay_line #(.WIDTH(PB), .DEPTH(DLAT + G2LAT)) u_payload_b (.clk(clk), .rst(rst),
        .d({g1_c, g1_r, g1_real, g1_x, g1_m, g1_v, g1_matched, g1_best}), .q(pb));
    wire dv_valid;
    delay_line #(.WIDTH(1), .DEPTH(DLAT + G2LAT), .RESET(1)) u_valid (.clk(clk), .rst(rst), .d(g1_valid),
        .q(dv_valid));
    wire [16*K-1:0] a_wu, a_m, a_v;
    wire [2:0]      a_bidx;
    wire [16:0]     a_d;
    wire [31:0]     a_sq;
    wire            a_one, a_sat;
    assign {a_wu, a_m, a_v, a_bidx, a_d, a_sq, a_one, a_sat} = pa;
    wire [15:0]     d_c, d_r;
    wire            d_real;
    wire [7:0]      d_x;
    wire [16*K-1:0] d_m, d_v;
    wire            d_matched;
    wire [2:0]      d_bidx;
    assign {d_c, d_r, d_real, d_x, d_m, d_v, d_matched, d_bidx} = pb;

    // ---- G2: mean, variance, weight normaliser (G2LAT = 3 clocks: input registers, then the calculators'
    // own stages; the mean calculator's result waits in two registers) ----
    reg  [15:0] m_sel;
    reg  [15:0] v_sel;
    // one loop variable per always block: a variable shared by a clocked and a combinational block has
    // conflicting drivers in synthesis
    integer ks;
    always @* begin
        m_sel = 16'd0;
        v_sel = 16'd0;
        for (ks = 0; ks < K; ks = ks + 1) begin
            if (ks[2:0] == a_bidx) begin
                m_sel = a_m[16*ks +: 16];
                v_sel = a_v[16*ks +: 16];
            end
        end
    end
    reg  [15:0]     e_alpha;
    reg  [19:0]     e_rcp;
    reg  [15:0]     e_m;
    reg  [15:0]     e_v;
    reg  [16:0]     e_d;
    reg  [31:0]     e_sq;
    reg  [16*K-1:0] e_wu;
    always @(posedge clk) begin
        e_alpha <= a_one ? 16'd32768 : {1'b0, alpha_qd};
        e_rcp   <= a_sat ? 20'hFFFFF : rcp_q;
        e_m     <= m_sel;
        e_v     <= v_sel;
        e_d     <= a_d;
        e_sq    <= a_sq;
        e_wu    <= a_wu;
    end
    wire [15:0] m_new_c;
    reg  [15:0] m_new_1;
    reg  [15:0] m_new;
    bg_mean_calculator u_mean_calculator (.m(e_m), .d(e_d), .alpha(e_alpha), .m_new(m_new_c));
    always @(posedge clk) begin
        m_new_1 <= m_new_c;
        m_new   <= m_new_1;
    end
    wire [15:0] v_new;
    bg_variance_calculator u_variance_calculator (.clk(clk), .v(e_v), .sq(e_sq), .alpha(e_alpha),
                                                  .min_var(min_var), .v_new(v_new));
    wire [16*K-1:0] wn;
    bg_weight_normaliser #(.K(K)) u_weight_normaliser (.clk(clk), .wu(e_wu), .rcp(e_rcp), .wn(wn));
    reg  [16*K-1:0] m2;
    reg  [16*K-1:0] v2;
    integer ku;
    always @* begin
        m2 = d_m;
        v2 = d_v;
        if (d_matched) begin
            for (ku = 0; ku < K; ku = ku + 1) begin
                if (ku[2:0] == d_bidx) begin
                    m2[16*ku +: 16] = m_new;
                    v2[16*ku +: 16] = v_new;
                end
            end
        end
    end
    reg             g2_valid;
    reg  [15:0]     g2_c;
    reg  [15:0]     g2_r;
    reg             g2_real;
    reg  [7:0]      g2_x;
    reg  [16*K-1:0] g2_w;
    reg  [16*K-1:0] g2_m;
    reg  [16*K-1:0] g2_v;
    integer kr;
    always @(posedge clk) begin
        if (rst) g2_valid <= 1'b0;
        else g2_valid <= dv_valid;
        g2_c    <= d_c;
        g2_r    <= d_r;
        g2_real <= d_real;
        g2_x    <= d_x;
        for (kr = 0; kr < K; kr = kr + 1) begin
            g2_w[16*kr +: 16] <= init ? ((kr == 0) ? 16'd32768 : 16'd0) : wn[16*kr +: 16];
            g2_m[16*kr +: 16] <= init ? {d_x, 8'd0} : m2[16*kr +: 16];
            g2_v[16*kr +: 16] <= init ? s0 : v2[16*kr +: 16];
        end
    end

    // ---- G3: background calculator (one clock of its own, then the output register); model write-back ----
    wire [15:0] bg;
    bg_background_calculator #(.K(K)) u_background_calculator (.clk(clk), .wn(g2_w), .m(g2_m), .bg(bg));
    reg         g3_valid;
    reg  [15:0] g3_c;
    reg  [15:0] g3_r;
    reg         g3_real;
    reg  [7:0]  g3_x;
    always @(posedge clk) begin
        if (rst) g3_valid <= 1'b0;
        else g3_valid <= g2_valid;
        g3_c    <= g2_c;
        g3_r    <= g2_r;
        g3_real <= g2_real;
        g3_x    <= g2_x;
        if (rst) out_valid <= 1'b0;
        else out_valid <= g3_valid;
        out_c    <= g3_c;
        out_r    <= g3_r;
        out_real <= g3_real;
        out_x    <= g3_x;
        out_bg   <= bg;
    end
    integer q;
    always @* begin
        wr_en   = g2_valid && g2_real;
        wr_data = {MW{1'b0}};
        for (q = 0; q < K; q = q + 1)
            wr_data[48*q +: 48] = {g2_v[16*q +: 16], g2_m[16*q +: 16], g2_w[16*q +: 16]};
    end
endmodule
