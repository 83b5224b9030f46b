// GMM memory controller (paper Fig. 7): scans the extended (H+1+PY) x (W+1+PX) grid once per frame, takes the
// pixel stream (valid/ready, start of frame, end of line), generates the read address of S(c, r) = M(c+I_x-1,
// r+I_y-1) in the previous frame's bank and the write address of the updated model in the other bank, and keeps
// the pixel line buffer (the previous row's pixels: the update of row r-1 runs while row r is scanned).
//
// Memory port (valid/ready, AXI-stream-like; a transfer is valid && ready at a rising edge):
//  * read request AR: mem_ar_valid, mem_ar_ready, mem_ar_addr = {bank, pixel index}; from a 2-entry queue, so
//    mem_ar_valid and mem_ar_addr are registers and hold until accepted;
//  * read data R: mem_r_valid, mem_r_ready, mem_r_data, one word per accepted request, in request order, any
//    number of cycles later; mem_r_ready is low only when the read-data queue is full, which the credits below
//    rule out (the core only issues requests it has room for);
//  * write W: mem_w_valid, mem_w_ready, mem_w_addr = {!bank, pixel index}, mem_w_data, in raster order, from the
//    write queue.
// The scan advances (adv) only when the pixel is there (or not needed), the tag queue has room for the position
// (c, r, X, X of row r-1, in range), the request queue has room (only positions in range read: the fill and the
// init frame read nothing) and a write credit is free (positions that produce a write: 1 <= c <= W, 1 <= r <= H).
// The tag queue's head goes to the interpolator (t_valid, t_word) when its read data has arrived or it needs none;
// from there on the pipeline never stalls, so the write credits (positions issued that will write, less the
// writes the memory accepted) are bounded by the write queue's depth: its pushes can never find it full.
// wr_idle: no write of the frame outstanding (frame_done waits for it: the next frame reads this bank).
module cmc_gmm_memory_controller #(
    parameter W    = 64,
    parameter H    = 48,
    parameter K    = 3,
    parameter PX   = 2,
    parameter PY   = 2,
    parameter PIXW = 12,
    parameter RQB  = 5,    // read (tag and read-data) queue depth 2^RQB
    parameter WQB  = 7     // write queue depth and write credits 2^WQB
) (
    input  wire               clk,
    input  wire               rst,
    input  wire               start,
    input  wire signed [17:0] ix,
    input  wire signed [17:0] iy,
    input  wire               init,
    input  wire               bank,
    input  wire               pix_valid,
    output wire               pix_ready,
    input  wire [7:0]         pix_data,
    input  wire               pix_sof,
    input  wire               pix_eol,
    output reg                proto_err,
    output wire               mem_ar_valid,
    input  wire               mem_ar_ready,
    output wire [PIXW:0]      mem_ar_addr,
    input  wire               mem_r_valid,
    output wire               mem_r_ready,
    input  wire [48*K-1:0]    mem_r_data,
    output wire               t_valid,
    output wire [15:0]        t_c,
    output wire [15:0]        t_r,
    output wire               t_inrange,
    output wire [7:0]         t_px,
    output wire [7:0]         t_plb,
    output wire [48*K-1:0]    t_word,
    output reg                scan_done,
    input  wire               wr_en_in,
    input  wire [48*K-1:0]    wr_data_in,
    output wire               mem_w_valid,
    input  wire               mem_w_ready,
    output wire [PIXW:0]      mem_w_addr,
    output wire [48*K-1:0]    mem_w_data,
    output wire               wr_idle,
    output wire [RQB:0]       rq_level,
    output wire [WQB:0]       wr_credits
);
    localparam CB = $clog2(W);
    localparam [15:0] W16 = W[15:0];
    localparam [15:0] H16 = H[15:0];
    localparam [15:0] CLAST = W[15:0] + PX[15:0];       // last scanned column
    localparam [15:0] RLAST = H[15:0] + PY[15:0];       // last scanned row
    localparam signed [19:0] W20 = W[19:0];
    localparam signed [19:0] H20 = H[19:0];
    localparam signed [31:0] W32 = W;

    localparam MW = 48 * K;
    localparam TW = 16 + 16 + 8 + 8 + 1;                 // tag: c, r, X, X of row r-1, in range
    localparam [RQB:0] RQ = 1 << RQB;
    localparam [WQB:0] ONE_W = 1;

    reg               scanning;
    reg  [15:0]       sc;
    reg  [15:0]       sr;
    reg  signed [31:0] rowbase;             // (sr + I_y - 1) * W
    reg  [PIXW-1:0]   wr_idx;               // pixel index of the next write the memory accepts
    reg  [7:0]        plb [0:W-1];

    // ---- queues: read requests (2), tags (2^RQB), read data (2^RQB), writes (2^WQB) ----
    wire [1:0]     ar_count;
    wire [RQB:0]   tq_count;
    wire [RQB:0]   rq_count;
    wire [WQB:0]   wq_count;
    wire [TW-1:0]  tq_head;
    reg  [WQB:0]   wcred;                   // positions issued that will write, less the writes accepted
    reg            q_valid;                 // the position registered at adv, pushed to the tag queue next
    reg  [15:0]    q_c;
    reg  [15:0]    q_r;
    reg  [7:0]     q_px;
    reg  [7:0]     q_plb;
    reg            q_inrange;

    wire needs_px = (sc < W16) && (sr < H16);
    wire will_wr  = (sc != 16'd0) && (sc <= W16) && (sr != 16'd0) && (sr <= H16);
    wire signed [19:0] scol = $signed({4'd0, sc}) + {{2{ix[17]}}, ix} - 20'sd1;
    wire signed [19:0] srow = $signed({4'd0, sr}) + {{2{iy[17]}}, iy} - 20'sd1;
    wire inrange = (scol >= 20'sd0) && (scol < W20) && (srow >= 20'sd0) && (srow < H20)
                   && (sc <= W16) && (sr <= H16) && !init;
    // room, from registered state only (no path from the memory's ready/valid inputs to the scan)
    wire tq_room = ({1'b0, tq_count} + {{RQB{1'b0}}, q_valid}) < {1'b0, RQ};
    wire ar_room = !ar_count[1];
    wire wr_room = !wcred[WQB];
    wire mem_ok  = tq_room && (!inrange || ar_room) && (!will_wr || wr_room);
    assign pix_ready = scanning && needs_px && mem_ok;
    wire adv = scanning && (!needs_px || pix_valid) && mem_ok;

    wire [PIXW-1:0] rd_idx = rowbase[PIXW-1:0] + scol[PIXW-1:0];
    wire signed [31:0] iy32 = {{14{iy[17]}}, iy};
    reg  signed [31:0] rowbase0;             // (I_y - 1) * W, registered (I_y is static during a frame)
    always @(posedge clk) rowbase0 <= (iy32 - 32'sd1) * W32;

    wire ar_fire = mem_ar_valid && mem_ar_ready;
    wire r_fire  = mem_r_valid && mem_r_ready;
    wire w_fire  = mem_w_valid && mem_w_ready;
    assign mem_ar_valid = ar_count != 2'd0;
    assign mem_r_ready  = !rq_count[RQB];
    assign mem_w_valid  = wq_count != {(WQB+1){1'b0}};
    mem_fifo #(.DW(PIXW + 1), .AW(1)) u_ar_queue (
        .clk(clk), .rst(rst), .push(adv && inrange), .din({bank, rd_idx}), .pop(ar_fire), .head(mem_ar_addr),
        .count(ar_count));
    // the tag queue's head is presented when its word has arrived (or it needs none); it leaves at once
    assign t_valid = (tq_count != {(RQB+1){1'b0}}) && (!t_inrange || rq_count != {(RQB+1){1'b0}});
    mem_fifo #(.DW(TW), .AW(RQB)) u_tag_queue (
        .clk(clk), .rst(rst), .push(q_valid), .din({q_c, q_r, q_px, q_plb, q_inrange}), .pop(t_valid),
        .head(tq_head), .count(tq_count));
    assign {t_c, t_r, t_px, t_plb, t_inrange} = tq_head;
    wire rq_pop = t_valid && t_inrange;
    mem_fifo #(.DW(MW), .AW(RQB)) u_read_data_queue (
        .clk(clk), .rst(rst), .push(r_fire), .din(mem_r_data), .pop(rq_pop),
        .head(t_word), .count(rq_count));
    mem_fifo #(.DW(MW), .AW(WQB)) u_write_queue (
        .clk(clk), .rst(rst), .push(wr_en_in), .din(wr_data_in), .pop(w_fire), .head(mem_w_data),
        .count(wq_count));
    assign mem_w_addr = {~bank, wr_idx};
    assign wr_idle = wcred == {(WQB+1){1'b0}};
    assign rq_level   = tq_count;
    assign wr_credits = wcred;

    always @(posedge clk) begin
        if (rst) begin
            scanning  <= 1'b0;
            scan_done <= 1'b0;
            q_valid   <= 1'b0;
            proto_err <= 1'b0;
            sc        <= 16'd0;
            sr        <= 16'd0;
            rowbase   <= 32'sd0;
            wr_idx    <= {PIXW{1'b0}};
            wcred     <= {(WQB+1){1'b0}};
        end else begin
            q_valid <= adv;
            if (adv && will_wr && !w_fire) wcred <= wcred + ONE_W;
            else if (w_fire && !(adv && will_wr)) wcred <= wcred - ONE_W;
            if (start) begin
                scanning  <= 1'b1;
                scan_done <= 1'b0;
                proto_err <= 1'b0;
                sc        <= 16'd0;
                sr        <= 16'd0;
                rowbase   <= rowbase0;
                wr_idx    <= {PIXW{1'b0}};
            end else begin
                if (adv) begin
                    if (sc == CLAST) begin
                        sc      <= 16'd0;
                        sr      <= sr + 16'd1;
                        rowbase <= rowbase + W32;
                        if (sr == RLAST) begin
                            scanning  <= 1'b0;
                            scan_done <= 1'b1;
                        end
                    end else begin
                        sc <= sc + 16'd1;
                    end
                    if (needs_px && ((pix_sof != (sc == 16'd0 && sr == 16'd0)) ||
                                     (pix_eol != (sc == W16 - 16'd1))))
                        proto_err <= 1'b1;
                end
                if (w_fire) wr_idx <= wr_idx + {{(PIXW-1){1'b0}}, 1'b1};
            end
        end
    end

    always @(posedge clk) begin
        if (adv) begin
            q_c       <= sc;
            q_r       <= sr;
            q_px      <= pix_data;
            q_inrange <= inrange;
        end
    end

    // pixel line buffer: read-first, one read and one write at the same address per scanned pixel
    always @(posedge clk) begin
        if (adv && sc < W16 && sr <= H16) begin
            q_plb <= plb[sc[CB-1:0]];
            if (sr < H16) plb[sc[CB-1:0]] <= pix_data;
        end
    end
endmodule
