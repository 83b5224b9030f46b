// Moving object detector core (Cho et al. 2018, Fig. 5): camera motion compensator (decomposition unit, GMM
// memory controller, interpolator), GMM based background generator, object finder. One pixel per clock in steady
// state; the GMM state (K x 48 bits per pixel, two banks) lives in external memory behind the mem_* port
// (valid/ready channels: read request AR, read data R, write W; see cmc_gmm_memory_controller.v).
//
// Protocol: the static configuration (cfg_*) is held stable. For each frame the driver sets frm_* and offers the
// pixels in raster order on pix_* (valid/ready; pix_sof on the first pixel, pix_eol on the last of each row).
// The core latches frm_* when it sees pix_valid && pix_sof while idle, streams the mask (mask_valid/mask_bit, raster
// order), emits one box_valid pulse per object, and pulses frame_done (with status: proto_err, overflow) at the end,
// once the memory has accepted every write of the frame (the next frame reads that bank).
module uavmod_core #(
    parameter W  = 64,
    parameter H  = 48,
    parameter K  = 3,
    parameter N  = 5,      // median window
    parameter LB = 12,     // label bits of the boundary finder
    parameter EB = 12,     // edge-list bits of the boundary finder
    parameter RQB = 5,     // memory port: read queue depth 2^RQB (reads in flight at one pixel per clock)
    parameter WQB = 7,     // memory port: write queue depth and write credits 2^WQB
    parameter PIXW = $clog2(W * H)   // derived: pixel index bits of one memory bank (do not override)
) (
    input  wire               clk,
    input  wire               rst,
    input  wire [15:0]        cfg_alpha_w,   // Q1.15
    input  wire [15:0]        cfg_w0,        // Q1.15
    input  wire [15:0]        cfg_s0,        // Q12.4
    input  wire [15:0]        cfg_min_var,   // Q12.4
    input  wire [7:0]         cfg_d2,        // Q4.4
    input  wire [15:0]        cfg_t,         // Q8.8
    input  wire [23:0]        cfg_min_area,  // pixels
    input  wire signed [23:0] frm_dx,        // Q15.8 pixels
    input  wire signed [23:0] frm_dy,        // Q15.8 pixels
    input  wire               frm_bypass,
    input  wire               frm_init,
    input  wire               pix_valid,
    output wire               pix_ready,
    input  wire [7:0]         pix_data,
    input  wire               pix_sof,
    input  wire               pix_eol,
    output wire               mem_ar_valid,
    input  wire               mem_ar_ready,
    output wire [PIXW:0]      mem_ar_addr,
    input  wire               mem_r_valid,
    output wire               mem_r_ready,
    input  wire [48*K-1:0]    mem_r_data,
    output wire               mem_w_valid,
    input  wire               mem_w_ready,
    output wire [PIXW:0]      mem_w_addr,
    output wire [48*K-1:0]    mem_w_data,
    output wire [RQB:0]       mem_rq_level,   // status: scan positions waiting for their read data
    output wire [WQB:0]       mem_wr_credits, // status: writes in flight (issued, not yet accepted)
    output wire               mask_valid,
    output wire               mask_bit,
    output wire               box_valid,
    output wire [15:0]        box_x0,
    output wire [15:0]        box_y0,
    output wire [15:0]        box_x1,
    output wire [15:0]        box_y1,
    output wire [23:0]        box_area,
    output wire               frame_done,
    output wire               busy,
    output wire               proto_err,
    output wire               overflow,
    output wire [LB-1:0]      n_labels
);
    localparam HALF = N / 2;
    localparam PX = HALF;
    localparam PY = HALF;

    wire of_done;

    // ---- per-frame registers and the decomposition unit ----
    reg               running;
    reg               start;
    reg               bank;
    reg  signed [23:0] dx_r;
    reg  signed [23:0] dy_r;
    reg               bypass_r;
    reg               init_r;
    wire signed [17:0] ix_c, iy_c;
    wire [7:0]         fx_c, fy_c;
    cmc_decomposition_unit u_du_x (.d(dx_r), .bypass(bypass_r), .i_part(ix_c), .f_part(fx_c));
    cmc_decomposition_unit u_du_y (.d(dy_r), .bypass(bypass_r), .i_part(iy_c), .f_part(fy_c));
    // the decomposition is registered, and the frame's blocks start two clocks after the frame registers are
    // latched (start_d): I, f and the memory controller's first row address (its own register) are settled by then
    reg  signed [17:0] ix, iy;
    reg  [7:0]         fx, fy;
    reg                start_1;
    reg                start_d;
    always @(posedge clk) begin
        ix <= ix_c;
        iy <= iy_c;
        fx <= fx_c;
        fy <= fy_c;
        if (rst) begin
            start_1 <= 1'b0;
            start_d <= 1'b0;
        end else begin
            start_1 <= start;
            start_d <= start_1;
        end
    end
    always @(posedge clk) begin
        if (rst) begin
            running <= 1'b0;
            start   <= 1'b0;
            bank    <= 1'b0;
            init_r  <= 1'b1;
        end else begin
            start <= 1'b0;
            if (!running && pix_valid && pix_sof) begin
                running  <= 1'b1;
                start    <= 1'b1;
                dx_r     <= frm_dx;
                dy_r     <= frm_dy;
                bypass_r <= frm_bypass;
                init_r   <= frm_init;
            end else if (running && frame_done) begin
                running <= 1'b0;
                bank    <= ~bank;
            end
        end
    end
    assign busy = running;

    // ---- GMM memory controller ----
    wire            t_valid, t_inrange;
    wire [15:0]     t_c, t_r;
    wire [7:0]      t_px, t_plb;
    wire [48*K-1:0] t_word;
    wire            scan_done;
    wire            g_wr_en;
    wire [48*K-1:0] g_wr_data;
    wire            wr_idle;
    cmc_gmm_memory_controller #(.W(W), .H(H), .K(K), .PX(PX), .PY(PY), .PIXW(PIXW), .RQB(RQB), .WQB(WQB))
    u_gmm_memory_controller (
        .clk(clk), .rst(rst), .start(start_d), .ix(ix), .iy(iy), .init(init_r), .bank(bank),
        .pix_valid(pix_valid), .pix_ready(pix_ready), .pix_data(pix_data), .pix_sof(pix_sof), .pix_eol(pix_eol),
        .proto_err(proto_err), .mem_ar_valid(mem_ar_valid), .mem_ar_ready(mem_ar_ready),
        .mem_ar_addr(mem_ar_addr), .mem_r_valid(mem_r_valid), .mem_r_ready(mem_r_ready), .mem_r_data(mem_r_data),
        .t_valid(t_valid), .t_c(t_c), .t_r(t_r), .t_inrange(t_inrange), .t_px(t_px), .t_plb(t_plb),
        .t_word(t_word), .scan_done(scan_done), .wr_en_in(g_wr_en), .wr_data_in(g_wr_data),
        .mem_w_valid(mem_w_valid), .mem_w_ready(mem_w_ready), .mem_w_addr(mem_w_addr), .mem_w_data(mem_w_data),
        .wr_idle(wr_idle), .rq_level(mem_rq_level), .wr_credits(mem_wr_credits));
    wire unused_scan_done = scan_done;

    // ---- interpolator ----
    wire            m_valid, m_real;
    wire [15:0]     m_c, m_r;
    wire [7:0]      m_x;
    wire [48*K-1:0] m_model;
    cmc_interpolator #(.W(W), .H(H), .K(K)) u_interpolator (
        .clk(clk), .rst(rst), .fx(fx), .fy(fy), .bypass(bypass_r), .w0(cfg_w0), .s0(cfg_s0),
        .t_valid(t_valid), .t_c(t_c), .t_r(t_r), .t_inrange(t_inrange), .t_px(t_px), .t_plb(t_plb),
        .t_word(t_word), .m_valid(m_valid), .m_c(m_c), .m_r(m_r), .m_real(m_real), .m_x(m_x),
        .m_model(m_model));

    // ---- GMM based background generator ----
    wire        b_valid, b_real;
    wire [15:0] b_c, b_r, b_bg;
    wire [7:0]  b_x;
    bg_generator #(.K(K)) u_bg_generator (
        .clk(clk), .rst(rst), .init(init_r), .aw(cfg_alpha_w), .w0(cfg_w0), .s0(cfg_s0), .min_var(cfg_min_var),
        .d2(cfg_d2), .in_valid(m_valid), .in_c(m_c), .in_r(m_r), .in_real(m_real), .in_x(m_x),
        .in_model(m_model), .out_valid(b_valid), .out_c(b_c), .out_r(b_r), .out_real(b_real), .out_x(b_x),
        .out_bg(b_bg), .wr_en(g_wr_en), .wr_data(g_wr_data));

    // ---- object finder ----
    object_finder #(.W(W), .H(H), .N(N), .LB(LB), .EB(EB)) u_object_finder (
        .clk(clk), .rst(rst), .start(start_d), .fg_enable(!init_r), .t(cfg_t), .min_area(cfg_min_area),
        .in_valid(b_valid), .in_c(b_c), .in_r(b_r), .in_real(b_real), .in_x(b_x), .in_bg(b_bg),
        .mask_valid(mask_valid), .mask_bit(mask_bit), .box_valid(box_valid), .box_x0(box_x0), .box_y0(box_y0),
        .box_x1(box_x1), .box_y1(box_y1), .box_area(box_area), .done(of_done), .overflow(overflow),
        .n_labels(n_labels));

    // ---- end of frame: the object finder is done and the memory has accepted every write of the frame ----
    reg of_done_r;
    always @(posedge clk) begin
        if (rst || start) of_done_r <= 1'b0;
        else if (of_done && !wr_idle) of_done_r <= 1'b1;
        else if (frame_done) of_done_r <= 1'b0;
    end
    assign frame_done = (of_done || of_done_r) && wr_idle;
endmodule
