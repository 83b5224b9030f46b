// Pipelined restoring divider: quo = floor(num / den), one quotient bit per stage, Q stages, one result per clock.
// Precondition (checked by the caller, which muxes a saturated value otherwise): num < den * 2^Q.
module pipe_divider #(
    parameter NUM_W = 31,
    parameter DEN_W = 16,
    parameter Q     = 15
) (
    input  wire             clk,
    input  wire [NUM_W-1:0] num,
    input  wire [DEN_W-1:0] den,
    output wire [Q-1:0]     quo
);
    localparam XW = ((NUM_W > DEN_W + Q) ? NUM_W : DEN_W + Q) + 1;
    wire [XW*Q-1:0]    rem_bus;       // stage i: partial remainder after deciding quotient bit Q-1-i
    wire [DEN_W*Q-1:0] den_bus;
    wire [Q*Q-1:0]     quo_bus;
    genvar i;
    generate
        for (i = 0; i < Q; i = i + 1) begin : g_stage
            wire [XW-1:0]    r_in;
            wire [DEN_W-1:0] d_in;
            wire [Q-1:0]     q_in;
            if (i == 0) begin : g_first
                assign r_in = {{(XW-NUM_W){1'b0}}, num};
                assign d_in = den;
                assign q_in = {Q{1'b0}};
            end else begin : g_next
                assign r_in = rem_bus[(i-1)*XW +: XW];
                assign d_in = den_bus[(i-1)*DEN_W +: DEN_W];
                assign q_in = quo_bus[(i-1)*Q +: Q];
            end
            wire [XW-1:0] sh  = {{(XW-DEN_W){1'b0}}, d_in} << (Q-1-i);
            wire          ge  = (r_in >= sh);
            reg  [XW-1:0]    rem;
            reg  [DEN_W-1:0] dd;
            reg  [Q-1:0]     qq;
            always @(posedge clk) begin
                rem <= ge ? r_in - sh : r_in;
                dd  <= d_in;
                qq  <= q_in | ({{(Q-1){1'b0}}, ge} << (Q-1-i));
            end
            assign rem_bus[i*XW +: XW]       = rem;
            assign den_bus[i*DEN_W +: DEN_W] = dd;
            assign quo_bus[i*Q +: Q]         = qq;
        end
    endgenerate
    assign quo = quo_bus[(Q-1)*Q +: Q];
    // the last stage's remainder and divisor are not needed (only the quotient)
    wire unused_last = ^{rem_bus[XW*Q-1 -: XW], den_bus[DEN_W*Q-1 -: DEN_W]};
endmodule
