// Object finder (paper Fig. 9): background subtractor, counter-based two 1-D median filter (horizontal, then
// vertical with the BW image buffer), boundary finder. Streams the filtered mask out in raster order.
module object_finder #(
    parameter W  = 64,
    parameter H  = 48,
    parameter N  = 5,
    parameter LB = 12,
    parameter EB = 12
) (
    input  wire        clk,
    input  wire        rst,
    input  wire        start,
    input  wire        fg_enable,
    input  wire [15:0] t,
    input  wire [23:0] min_area,
    input  wire        in_valid,
    input  wire [15:0] in_c,
    input  wire [15:0] in_r,
    input  wire        in_real,
    input  wire [7:0]  in_x,
    input  wire [15:0] in_bg,
    output wire        mask_valid,
    output wire        mask_bit,
    output wire        box_valid,
    output wire [15:0] box_x0,
    output wire [15:0] box_y0,
    output wire [15:0] box_x1,
    output wire [15:0] box_y1,
    output wire [23:0] box_area,
    output wire        done,
    output wire        overflow,
    output wire [LB-1:0] n_labels
);
    wire bw;
    of_background_subtractor u_background_subtractor (.x(in_x), .bg(in_bg), .t(t), .enable(fg_enable && in_real),
                                                      .bw(bw));
    reg         s_valid;
    reg  [15:0] s_c;
    reg  [15:0] s_r;
    reg         s_bit;
    always @(posedge clk) begin
        if (rst) s_valid <= 1'b0;
        else s_valid <= in_valid;
        s_c   <= in_c;
        s_r   <= in_r;
        s_bit <= bw;
    end
    wire        h_valid, h_bit;
    wire [15:0] h_c, h_r;
    of_median_h #(.W(W), .N(N)) u_median_h (.clk(clk), .rst(rst), .in_valid(s_valid), .in_c(s_c), .in_r(s_r),
        .in_bit(s_bit), .out_valid(h_valid), .out_c(h_c), .out_r(h_r), .out_bit(h_bit));
    wire        v_valid, v_bit;
    wire [15:0] v_c, v_r;
    of_median_v #(.W(W), .H(H), .N(N)) u_median_v (.clk(clk), .rst(rst), .in_valid(h_valid), .in_c(h_c),
        .in_r(h_r), .in_bit(h_bit), .out_valid(v_valid), .out_c(v_c), .out_r(v_r), .out_bit(v_bit));
    assign mask_valid = v_valid;
    assign mask_bit   = v_bit;
    of_boundary_finder #(.W(W), .H(H), .LB(LB), .EB(EB)) u_boundary_finder (.clk(clk), .rst(rst), .start(start),
        .in_valid(v_valid), .in_c(v_c), .in_r(v_r), .in_bit(v_bit), .min_area(min_area), .box_valid(box_valid),
        .box_x0(box_x0), .box_y0(box_y0), .box_x1(box_x1), .box_y1(box_y1), .box_area(box_area), .done(done),
        .overflow(overflow), .n_labels(n_labels));
endmodule
