// Synchronous first-in first-out queue of 2^AW words of DW bits (the memory port's queues): a register-file
// (distributed RAM) store with an asynchronous read of the head, so that the head is valid in the cycle the queue
// is not empty. push: write din at the tail (the caller guarantees room: count < 2^AW, or a pop in the same cycle);
// pop: drop the head (the caller guarantees count > 0). count is a register (no path from push or pop to it within
// a cycle), so callers can decide room and presence from registered state only.
module mem_fifo #(
    parameter DW = 8,
    parameter AW = 2
) (
    input  wire          clk,
    input  wire          rst,
    input  wire          push,
    input  wire [DW-1:0] din,
    input  wire          pop,
    output wire [DW-1:0] head,
    output reg  [AW:0]   count
);
    localparam [AW-1:0] ONE_P = 1;
    localparam [AW:0]   ONE_C = 1;
    reg [DW-1:0] mem [0:(1 << AW)-1];
    reg [AW-1:0] wp;
    reg [AW-1:0] rp;
    assign head = mem[rp];
    always @(posedge clk) begin
        if (push) mem[wp] <= din;
    end
    always @(posedge clk) begin
        if (rst) begin
            wp    <= {AW{1'b0}};
            rp    <= {AW{1'b0}};
            count <= {(AW+1){1'b0}};
        end else begin
            if (push) wp <= wp + ONE_P;
            if (pop) rp <= rp + ONE_P;
            if (push && !pop) count <= count + ONE_C;
            else if (pop && !push) count <= count - ONE_C;
        end
    end
endmodule
