// Delay of DEPTH clocks (DEPTH >= 1). RESET=1: a shift register cleared by rst (for valid bits). RESET=0 and
// DEPTH >= 3: a circular buffer of DEPTH-1 words with a registered read (maps to SRL/LUT RAM or block RAM), so
// that wide payloads are written once per clock instead of being shifted through DEPTH registers.
module delay_line #(
    parameter WIDTH = 1,
    parameter DEPTH = 1,
    parameter RESET = 0
) (
    input  wire             clk,
    input  wire             rst,
    input  wire [WIDTH-1:0] d,
    output wire [WIDTH-1:0] q
);
    generate
        if (RESET == 0 && DEPTH >= 3) begin : g_ram
            localparam AB = $clog2(DEPTH - 1);
            localparam integer LASTI = DEPTH - 2;
            localparam [AB-1:0] LAST = LASTI[AB-1:0];
            reg [WIDTH-1:0] mem [0:DEPTH-2];
            reg [WIDTH-1:0] q_r;
            reg [AB-1:0]    ptr;
            always @(posedge clk) begin
                q_r      <= mem[ptr];
                mem[ptr] <= d;
                if (rst || ptr == LAST) ptr <= {AB{1'b0}};
                else ptr <= ptr + {{(AB-1){1'b0}}, 1'b1};
            end
            assign q = q_r;
        end else if (DEPTH == 1) begin : g_one
            reg [WIDTH-1:0] sr;
            always @(posedge clk) begin
                if (RESET != 0 && rst) sr <= {WIDTH{1'b0}};
                else sr <= d;
            end
            assign q = sr;
        end else begin : g_many
            reg [WIDTH*DEPTH-1:0] sr;
            always @(posedge clk) begin
                if (RESET != 0 && rst) sr <= {WIDTH*DEPTH{1'b0}};
                else sr <= {sr[WIDTH*(DEPTH-1)-1:0], d};
            end
            assign q = sr[WIDTH*DEPTH-1 -: WIDTH];
        end
    endgenerate
endmodule
