// Counter-based 1-D binary median filter, vertical, with the BW image buffer (paper Fig. 9/10): per column the
// last N-1 filtered bits are kept in a line memory (N-1 bits x W). out(c, r - N/2) = 1 when more than N/2 of the
// column's rows r-N+1 .. r are 1 (rows < 0 count as 0; PY >= N/2 pad rows of 0 flush the bottom of the frame).
module of_median_v #(
    parameter W = 64,
    parameter H = 48,
    parameter N = 5
) (
    input  wire        clk,
    input  wire        rst,
    input  wire        in_valid,
    input  wire [15:0] in_c,
    input  wire [15:0] in_r,
    input  wire        in_bit,
    output reg         out_valid,
    output reg  [15:0] out_c,
    output reg  [15:0] out_r,
    output reg         out_bit
);
    localparam HALF = N / 2;
    localparam [15:0] HALF16 = HALF[15:0];
    localparam [15:0] H16 = H[15:0];
    localparam CB = $clog2(W);
    generate
        if (N == 1) begin : g_pass
            always @(posedge clk) begin
                if (rst) out_valid <= 1'b0;
                else out_valid <= in_valid && (in_r < H16);
                out_c   <= in_c;
                out_r   <= in_r;
                out_bit <= in_bit;
            end
        end else begin : g_filter
            reg  [N-2:0] bwbuf [0:W-1];      // BW image buffer: bit j = row r-1-j of this column
            reg  [N-2:0] hist_q;
            reg          v1_valid;
            reg  [15:0]  v1_c;
            reg  [15:0]  v1_r;
            reg          v1_bit;
            always @(posedge clk) begin
                if (in_valid) hist_q <= bwbuf[in_c[CB-1:0]];
                if (rst) v1_valid <= 1'b0;
                else v1_valid <= in_valid;
                v1_c   <= in_c;
                v1_r   <= in_r;
                v1_bit <= in_bit;
            end
            reg [N-2:0] hmask;
            reg [7:0]   cnt;
            integer j;
            always @* begin
                cnt = {7'd0, v1_bit};
                for (j = 0; j < N - 1; j = j + 1) begin
                    hmask[j] = hist_q[j] && (v1_r > j[15:0]);
                    cnt = cnt + {7'd0, hmask[j]};
                end
            end
            wire [15:0] orow = v1_r - HALF16;
            always @(posedge clk) begin
                if (v1_valid) begin
                    bwbuf[v1_c[CB-1:0]] <= {hmask[N-3:0], v1_bit};
                end
                if (rst) out_valid <= 1'b0;
                else out_valid <= v1_valid && (v1_r >= HALF16) && (orow < H16);
                out_c   <= v1_c;
                out_r   <= orow;
                out_bit <= (cnt > HALF[7:0]);
            end
        end
    endgenerate
endmodule
