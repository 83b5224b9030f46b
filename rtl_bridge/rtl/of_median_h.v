// Counter-based 1-D binary median filter, horizontal (paper Fig. 10): out(c) = 1 when more than N/2 of
// in(c-N/2 .. c+N/2) are 1; outside the row counts as 0. Input: the raster stream including PX >= N/2 pad
// columns (value 0) after each row; output (c - N/2, r) when the input reaches column c, for real columns only.
module of_median_h #(
    parameter W = 64,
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
    localparam [15:0] W16 = W[15:0];
    reg  [N-1:0] win;
    wire [N-1:0] win_n = (in_c == 16'd0) ? {{(N-1){1'b0}}, in_bit} : ((win << 1) | {{(N-1){1'b0}}, in_bit});
    reg  [7:0] cnt;
    integer i;
    always @* begin
        cnt = 8'd0;
        for (i = 0; i < N; i = i + 1) cnt = cnt + {7'd0, win_n[i]};
    end
    wire [15:0] oc = in_c - HALF16;
    always @(posedge clk) begin
        if (rst) out_valid <= 1'b0;
        else out_valid <= in_valid && (in_c >= HALF16) && (oc < W16);
        if (in_valid) begin
            win     <= win_n;
            out_c   <= oc;
            out_r   <= in_r;
            out_bit <= (cnt > HALF[7:0]);
        end
    end
endmodule
