// GMM memory controller (paper Fig. 7): scans the extended (H+1+PY) x (W+1+PX) grid once per frame, takes the
// pixel stream (valid/ready, start of frame, end of line), generates the read address of S(c, r) = M(c+I_x-1,
// r+I_y-1) in the previous frame's bank and the write address of the updated model in the other bank, and keeps
// the pixel line buffer (the previous row's pixels: the update of row r-1 runs while row r is scanned).
// Memory read latency: mem_rd_data is sampled in the cycle after mem_rd_en is high (a synchronous SRAM).
module cmc_gmm_memory_controller #(
    parameter W    = 64,
    parameter H    = 48,
    parameter K    = 3,
    parameter PX   = 2,
    parameter PY   = 2,
    parameter PIXW = 12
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
    output reg                mem_rd_en,
    output reg  [PIXW:0]      mem_rd_addr,
    output reg                t_valid,
    output reg  [15:0]        t_c,
    output reg  [15:0]        t_r,
    output reg                t_inrange,
    output reg  [7:0]         t_px,
    output reg  [7:0]         t_plb,
    output reg                scan_done,
    input  wire               wr_en_in,
    input  wire [48*K-1:0]    wr_data_in,
    output reg                mem_wr_en,
    output reg  [PIXW:0]      mem_wr_addr,
    output reg  [48*K-1:0]    mem_wr_data
);
    localparam CB = $clog2(W);
    localparam [15:0] W16 = W[15:0];
    localparam [15:0] H16 = H[15:0];
    localparam [15:0] CLAST = W[15:0] + PX[15:0];       // last scanned column
    localparam [15:0] RLAST = H[15:0] + PY[15:0];       // last scanned row
    localparam signed [19:0] W20 = W[19:0];
    localparam signed [19:0] H20 = H[19:0];
    localparam signed [31:0] W32 = W;

    reg               scanning;
    reg  [15:0]       sc;
    reg  [15:0]       sr;
    reg  signed [31:0] rowbase;             // (sr + I_y - 1) * W
    reg  [PIXW-1:0]   wr_idx;
    reg  [7:0]        plb [0:W-1];

    wire needs_px = (sc < W16) && (sr < H16);
    assign pix_ready = scanning && needs_px;
    wire adv = scanning && (!needs_px || pix_valid);

    wire signed [19:0] scol = $signed({4'd0, sc}) + {{2{ix[17]}}, ix} - 20'sd1;
    wire signed [19:0] srow = $signed({4'd0, sr}) + {{2{iy[17]}}, iy} - 20'sd1;
    wire inrange = (scol >= 20'sd0) && (scol < W20) && (srow >= 20'sd0) && (srow < H20)
                   && (sc <= W16) && (sr <= H16) && !init;
    wire [PIXW-1:0] rd_idx = rowbase[PIXW-1:0] + scol[PIXW-1:0];
    wire signed [31:0] iy32 = {{14{iy[17]}}, iy};
    reg  signed [31:0] rowbase0;             // (I_y - 1) * W, registered (I_y is static during a frame)
    always @(posedge clk) rowbase0 <= (iy32 - 32'sd1) * W32;

    always @(posedge clk) begin
        if (rst) begin
            scanning  <= 1'b0;
            scan_done <= 1'b0;
            t_valid   <= 1'b0;
            mem_rd_en <= 1'b0;
            mem_wr_en <= 1'b0;
            proto_err <= 1'b0;
            sc        <= 16'd0;
            sr        <= 16'd0;
            rowbase   <= 32'sd0;
            wr_idx    <= {PIXW{1'b0}};
        end else begin
            t_valid   <= adv;
            mem_rd_en <= adv && inrange;
            if (start) begin
                scanning  <= 1'b1;
                scan_done <= 1'b0;
                proto_err <= 1'b0;
                sc        <= 16'd0;
                sr        <= 16'd0;
                rowbase   <= rowbase0;
                wr_idx    <= {PIXW{1'b0}};
            end else if (adv) begin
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
                if (needs_px && ((pix_sof != (sc == 16'd0 && sr == 16'd0)) || (pix_eol != (sc == W16 - 16'd1))))
                    proto_err <= 1'b1;
            end
            mem_wr_en <= wr_en_in;
            if (wr_en_in) wr_idx <= wr_idx + {{(PIXW-1){1'b0}}, 1'b1};
        end
    end

    always @(posedge clk) begin
        if (adv) begin
            t_c         <= sc;
            t_r         <= sr;
            t_px        <= pix_data;
            t_inrange   <= inrange;
            mem_rd_addr <= {bank, rd_idx};
        end
        mem_wr_addr <= {~bank, wr_idx};
        mem_wr_data <= wr_data_in;
    end

    // pixel line buffer: read-first, one read and one write at the same address per scanned pixel
    always @(posedge clk) begin
        if (adv && sc < W16 && sr <= H16) begin
            t_plb <= plb[sc[CB-1:0]];
            if (sr < H16) plb[sc[CB-1:0]] <= pix_data;
        end
    end
endmodule
