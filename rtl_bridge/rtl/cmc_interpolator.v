// Interpolator (paper Fig. 7, eqs. 12-17) with the integer-shift fill (Fig. 2): for every scanned grid point
// S(c, r) is the model word read from memory or the fill (w0, X(min(c,W-1), min(r,H-1)), s0^2); the x stage
// forms Sx(c-1, r) = f_x S(c-1, r) + (1 - f_x) S(c, r); the y stage keeps the previous Sx row in a line buffer and
// forms M'(c, r-1) = f_y Sx(c, r-1) + (1 - f_y) Sx(c, r). With bypass set, Sx = S(c, r) and M' = Sx(c, r), i.e.
// M'(u, v) = S(u+1, v+1): the exact integer shift of the sw-carry scheme.
// Model word per Gaussian k: [48k +: 16] weight Q1.15, [48k+16 +: 16] mean Q8.8, [48k+32 +: 16] variance Q12.4.
module cmc_interpolator #(
    parameter W = 64,
    parameter H = 48,
    parameter K = 3
) (
    input  wire            clk,
    input  wire            rst,
    input  wire [7:0]      fx,
    input  wire [7:0]      fy,
    input  wire            bypass,
    input  wire [15:0]     w0,
    input  wire [15:0]     s0,
    input  wire            t_valid,
    input  wire [15:0]     t_c,
    input  wire [15:0]     t_r,
    input  wire            t_inrange,
    input  wire [7:0]      t_px,
    input  wire [7:0]      t_plb,
    input  wire [48*K-1:0] t_word,     // the model word read for this position (used when t_inrange)
    output reg             m_valid,
    output reg  [15:0]     m_c,
    output reg  [15:0]     m_r,
    output reg             m_real,
    output reg  [7:0]      m_x,
    output reg  [48*K-1:0] m_model
);
    localparam MW = 48 * K;
    localparam CB = $clog2(W);
    localparam [15:0] W16 = W[15:0];
    localparam [15:0] H16 = H[15:0];

    // ---- S stage: model word or fill, registered (the pixel line buffer's block RAM output and the fill/select
    // multiplexers get a clock of their own, apart from the x stage's multiply-add) ----
    reg  [7:0]    xfill_hold;
    wire [7:0]    xfill = (t_c < W16) ? ((t_r < H16) ? t_px : t_plb) : xfill_hold;
    wire [MW-1:0] fill_word = {K{s0, xfill, 8'd0, w0}};
    reg           s_valid;
    reg  [15:0]   s_c;
    reg  [15:0]   s_r;
    reg  [7:0]    s_plb;
    reg  [MW-1:0] s_cur;
    always @(posedge clk) begin
        if (rst) s_valid <= 1'b0;
        else s_valid <= t_valid;
        if (t_valid) begin
            xfill_hold <= xfill;
            s_c        <= t_c;
            s_r        <= t_r;
            s_plb      <= t_plb;
            s_cur      <= t_inrange ? t_word : fill_word;
        end
    end

    // ---- x stage: the differences S(c-1, r) - S(c, r) registered (w), then the lerps' two clocks (free-running,
    // the token's side data beside them in delay lines) ----
    reg  [MW-1:0] s_prev;
    reg  [7:0]    xu_prev;
    reg           w_valid;
    reg  [15:0]   w_c;
    reg  [15:0]   w_r;
    reg  [7:0]    w_xu;
    reg  [MW-1:0] w_b;
    reg  [17*3*K-1:0] w_dab;
    integer jd;
    always @(posedge clk) begin
        if (rst) w_valid <= 1'b0;
        else w_valid <= s_valid && (s_c != 16'd0);
        if (s_valid) begin
            s_prev  <= s_cur;
            xu_prev <= s_plb;
            w_c     <= s_c - 16'd1;
            w_r     <= s_r;
            w_xu    <= xu_prev;
            w_b     <= s_cur;
            for (jd = 0; jd < 3 * K; jd = jd + 1)
                w_dab[17*jd +: 17] <= {1'b0, s_prev[16*jd +: 16]} - {1'b0, s_cur[16*jd +: 16]};
        end
    end
    wire [MW-1:0] x_sx;
    genvar j;
    generate
        for (j = 0; j < 3 * K; j = j + 1) begin : g_lx
            cmc_lerp u_lerp (.clk(clk), .f(fx), .bypass(bypass), .dab(w_dab[17*j +: 17]), .b(w_b[16*j +: 16]),
                .y(x_sx[16*j +: 16]));
        end
    endgenerate
    wire          x_valid;
    wire [15:0]   x_c, x_r;
    wire [7:0]    x_xu;
    delay_line #(.WIDTH(1), .DEPTH(2), .RESET(1)) u_x_valid (.clk(clk), .rst(rst), .d(w_valid), .q(x_valid));
    delay_line #(.WIDTH(40), .DEPTH(2)) u_x_side (.clk(clk), .rst(rst), .d({w_c, w_r, w_xu}), .q({x_c, x_r, x_xu}));

    // ---- y stage: Sx line buffer (read-first) ----
    reg  [MW-1:0] slb [0:W-1];
    reg  [MW-1:0] slb_q;
    reg           y_valid;
    reg  [15:0]   y_c;
    reg  [15:0]   y_r;
    reg  [7:0]    y_xu;
    reg  [MW-1:0] y_sx;
    always @(posedge clk) begin
        if (x_valid && x_c < W16 && x_r <= H16) begin
            slb_q <= slb[x_c[CB-1:0]];
            slb[x_c[CB-1:0]] <= x_sx;
        end
    end
    always @(posedge clk) begin
        if (rst) y_valid <= 1'b0;
        else y_valid <= x_valid && (x_r != 16'd0);
        if (x_valid) begin
            y_c  <= x_c;
            y_r  <= x_r - 16'd1;
            y_xu <= x_xu;
            y_sx <= x_sx;
        end
    end
    // the line buffer's block RAM output, less Sx(c, r), is registered (z) before the y lerps' two clocks
    reg           z_valid;
    reg  [15:0]   z_c;
    reg  [15:0]   z_r;
    reg  [7:0]    z_xu;
    reg  [MW-1:0] z_sx;
    reg  [17*3*K-1:0] z_dab;
    always @(posedge clk) begin
        if (rst) z_valid <= 1'b0;
        else z_valid <= y_valid;
        if (y_valid) begin
            z_c  <= y_c;
            z_r  <= y_r;
            z_xu <= y_xu;
            z_sx <= y_sx;
            for (jd = 0; jd < 3 * K; jd = jd + 1)
                z_dab[17*jd +: 17] <= {1'b0, slb_q[16*jd +: 16]} - {1'b0, y_sx[16*jd +: 16]};
        end
    end
    wire [MW-1:0] my_lerp;
    generate
        for (j = 0; j < 3 * K; j = j + 1) begin : g_ly
            cmc_lerp u_lerp (.clk(clk), .f(fy), .bypass(bypass), .dab(z_dab[17*j +: 17]), .b(z_sx[16*j +: 16]),
                .y(my_lerp[16*j +: 16]));
        end
    endgenerate
    wire          q_valid;
    wire [15:0]   q_c, q_r;
    wire [7:0]    q_xu;
    delay_line #(.WIDTH(1), .DEPTH(2), .RESET(1)) u_q_valid (.clk(clk), .rst(rst), .d(z_valid), .q(q_valid));
    delay_line #(.WIDTH(40), .DEPTH(2)) u_q_side (.clk(clk), .rst(rst), .d({z_c, z_r, z_xu}), .q({q_c, q_r, q_xu}));
    always @(posedge clk) begin
        if (rst) m_valid <= 1'b0;
        else m_valid <= q_valid;
        if (q_valid) begin
            m_c     <= q_c;
            m_r     <= q_r;
            m_real  <= (q_c < W16) && (q_r < H16);
            m_x     <= q_xu;
            m_model <= my_lerp;
        end
    end
endmodule
