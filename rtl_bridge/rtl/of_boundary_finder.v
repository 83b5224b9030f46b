// Boundary finder (paper Fig. 9): streaming connected-component labelling of the median-filtered BW image with
// 8-connectivity, and box merging. Reproduces detector/postprocess.find_objects: every 8-connected region with at
// least min_area pixels gives one box (x0, y0, x1, y1 inclusive, area = pixel count); the driver sorts them.
//
// Streaming pass (one pixel per clock): provisional labels from the left (W), upper-left (NW), upper (N) and
// upper-right (NE) neighbours, kept for the previous row in a label line buffer. A pixel takes W's label, else N's,
// else NW's, else NE's, else a new one. Contiguous pixels of a row share one label, so at most one equivalence
// per pixel can arise (W or NW with NE across a gap at N); it is appended to the edge memory. Each run of 1s is
// accumulated in registers and merged into its label's statistics (bbox, area) when it ends.
// Pipeline for the clock: L0 reads the label line buffer, L1 decides the label, L2 deduplicates and appends the
// candidate edge; a run's statistics update reads the table at E0, has the data at E1, registers it and writes
// the merge at E2 (forwarding the two writes before it).
// End of frame, one step every other clock (a table read, its data registered, then used): (1) union-find over the
// edge list, linking the larger root to the smaller; (2) labels in ascending order are pointed at their root
// (parent[l] < l, so parent[parent[l]] is already a root) and their statistics merged into the root's; (3) roots
// with area >= min_area are emitted on the box port.
// Capacity: 2^LB - 1 labels and 2^EB edges per frame; beyond that the overflow flag is set (result not exact).
module of_boundary_finder #(
    parameter W  = 64,
    parameter H  = 48,
    parameter LB = 12,
    parameter EB = 12
) (
    input  wire        clk,
    input  wire        rst,
    input  wire        start,
    input  wire        in_valid,
    input  wire [15:0] in_c,
    input  wire [15:0] in_r,
    input  wire        in_bit,
    input  wire [23:0] min_area,
    output reg         box_valid,
    output reg  [15:0] box_x0,
    output reg  [15:0] box_y0,
    output reg  [15:0] box_x1,
    output reg  [15:0] box_y1,
    output reg  [23:0] box_area,
    output reg         done,
    output reg         overflow,
    output reg  [LB-1:0] n_labels
);
    localparam CB = $clog2(W);
    localparam [15:0] WLAST = W[15:0] - 16'd1;
    localparam [15:0] HLAST = H[15:0] - 16'd1;
    localparam SB = 16 * 4 + 24;                 // statistics word: x0, x1, y0, y1, area
    localparam [LB-1:0] LMAX = {LB{1'b1}};
    localparam [EB:0] EMAX = {1'b1, {EB{1'b0}}};

    // ---- memories ----
    reg [LB-1:0]   lbuf   [0:W-1];              // labels of the previous row
    reg [LB-1:0]   parent [0:(1<<LB)-1];
    reg [SB-1:0]   stats  [0:(1<<LB)-1];
    reg [2*LB-1:0] edges  [0:(1<<EB)-1];

    // ---- L0: input token + label line buffer read (NE, or col 0 for the next row) ----
    reg          l0_valid;
    reg  [15:0]  l0_c;
    reg  [15:0]  l0_r;
    reg          l0_bit;
    reg [LB-1:0] lbuf_q;
    wire [CB-1:0] ra = (in_c == WLAST) ? {CB{1'b0}} : in_c[CB-1:0] + {{(CB-1){1'b0}}, 1'b1};
    always @(posedge clk) begin
        if (in_valid) lbuf_q <= lbuf[ra];
        if (rst || start) l0_valid <= 1'b0;
        else l0_valid <= in_valid;
        l0_c   <= in_c;
        l0_r   <= in_r;
        l0_bit <= in_bit;
    end

    // ---- L1: label decision ----
    reg [LB-1:0] n_next;                         // N for column 0 of the next row
    reg [LB-1:0] ne_prev;
    reg [LB-1:0] n_prev;
    reg [LB-1:0] left_lab;
    reg [LB-1:0] next_lab;
    reg [EB:0]   e_cnt;
    reg [LB-1:0] last_ea;
    reg [LB-1:0] last_eb;
    reg          any_edge;
    reg          c_valid;                        // L2: the candidate edge of the previous clock
    reg [LB-1:0] c_ea;
    reg [LB-1:0] c_eb;
    reg [LB-1:0] run_lab;
    reg [15:0]   run_x0;
    reg [23:0]   run_cnt;
    reg          run_fresh;

    wire [LB-1:0] zero_l = {LB{1'b0}};
    wire [LB-1:0] ne   = (l0_r != 16'd0 && l0_c != WLAST) ? lbuf_q : zero_l;
    wire [LB-1:0] nn   = (l0_c == 16'd0) ? n_next : ne_prev;
    wire [LB-1:0] nw   = (l0_c == 16'd0) ? zero_l : n_prev;
    wire [LB-1:0] left = (l0_c == 16'd0) ? zero_l : left_lab;
    reg  [LB-1:0] lab;
    reg           alloc;
    reg           edge_v;
    always @* begin
        lab    = zero_l;
        alloc  = 1'b0;
        edge_v = 1'b0;
        if (l0_bit) begin
            if (left != zero_l) begin
                lab = left;
                if (nn == zero_l && ne != zero_l && ne != left) begin
                    edge_v = 1'b1;                // edge (left, ne)
                end
            end else if (nn != zero_l) begin
                lab = nn;
            end else if (nw != zero_l) begin
                lab = nw;
                if (ne != zero_l && ne != nw) begin
                    edge_v = 1'b1;                // edge (nw, ne)
                end
            end else if (ne != zero_l) begin
                lab = ne;
            end else begin
                lab   = next_lab;
                alloc = 1'b1;
            end
        end
    end
    // run end event
    wire run_end_here = l0_valid && l0_bit && (l0_c == WLAST);
    wire run_end_gap  = l0_valid && !l0_bit && (left != zero_l);
    wire          ev      = run_end_here || run_end_gap;
    wire          ev_new  = l0_bit && (left == zero_l);      // the run is this pixel alone
    wire [LB-1:0] ev_lab  = ev_new ? lab : run_lab;
    wire [15:0]   ev_x0   = ev_new ? l0_c : run_x0;
    wire [15:0]   ev_x1   = l0_bit ? l0_c : l0_c - 16'd1;
    wire [23:0]   ev_cnt  = ev_new ? 24'd1 : (l0_bit ? run_cnt + 24'd1 : run_cnt);
    wire          ev_fresh = ev_new ? alloc : run_fresh;
    wire frame_last = l0_valid && (l0_c == WLAST) && (l0_r == HLAST);

    // ---- resolution FSM state ----
    localparam [3:0] S_STREAM = 4'd0, S_WAIT = 4'd1, S_E_RD = 4'd2, S_E_USE = 4'd3, S_FA = 4'd4,
                     S_FB = 4'd5, S_LINK = 4'd6, S_R_RD = 4'd7, S_R_P = 4'd8, S_R_PP = 4'd9,
                     S_R_SL = 4'd10, S_R_SR = 4'd11, S_P_RD = 4'd12, S_P_CHK = 4'd13, S_DONE = 4'd14,
                     S_IDLE = 4'd15;
    reg [3:0]    st;
    reg [1:0]    wcnt;
    reg [EB:0]   e_idx;
    reg [LB-1:0] fx;
    reg [LB-1:0] ra_root;
    reg [LB-1:0] eb_s;
    reg [LB-1:0] l_idx;
    reg [LB-1:0] root;
    reg [SB-1:0] sl;
    reg [LB-1:0] par_q;
    reg [SB-1:0] st_q;
    reg [2*LB-1:0] e_q;
    // the resolution steps every other clock (act): a table read is issued on an act clock, its data (par_q,
    // st_q, e_q) registered on the next (par_d, st_d, e_d) and used on the act clock after, so that no path runs
    // from a table's output through logic into a table's address or data
    reg          ph;
    wire         act = !ph;
    reg [LB-1:0] par_d;
    reg [SB-1:0] st_d;
    reg [2*LB-1:0] e_d;

    // statistics RMW of run events (streaming): read at the event, write one cycle later
    reg          e0_valid;
    reg [LB-1:0] e0_lab;
    reg [15:0]   e0_x0;
    reg [15:0]   e0_x1;
    reg [15:0]   e0_y;
    reg [23:0]   e0_cnt;
    reg          e0_fresh;
    wire streaming = (st == S_STREAM) || (st == S_WAIT);
    // read addresses, from the state and the data of this cycle (the FSM uses the data in the next state)
    reg [LB-1:0] par_ra;
    reg [LB-1:0] st_ra_f;
    reg [EB-1:0] e_ra;
    always @* begin
        par_ra  = l_idx;
        st_ra_f = l_idx;
        e_ra    = e_idx[EB-1:0];
        case (st)
            S_E_USE: par_ra = e_d[2*LB-1:LB];
            S_FA:    par_ra = (par_d == fx) ? eb_s : par_d;
            S_FB:    par_ra = par_d;
            S_R_P:   par_ra = par_d;
            S_R_SL:  st_ra_f = root;
            default: ;
        endcase
    end
    wire [LB-1:0] st_ra = streaming ? e0_lab : st_ra_f;
    always @(posedge clk) begin
        st_q  <= stats[st_ra];
        par_q <= parent[par_ra];
        e_q   <= edges[e_ra];
        if (ph) begin
            par_d <= par_q;
            st_d  <= st_q;
            e_d   <= e_q;
        end
    end
    function [SB-1:0] merge;
        input [SB-1:0] a;
        input [SB-1:0] b;
        reg [15:0] x0, x1, y0, y1;
        begin
            x0 = (a[SB-1 -: 16] < b[SB-1 -: 16]) ? a[SB-1 -: 16] : b[SB-1 -: 16];
            x1 = (a[SB-17 -: 16] > b[SB-17 -: 16]) ? a[SB-17 -: 16] : b[SB-17 -: 16];
            y0 = (a[SB-33 -: 16] < b[SB-33 -: 16]) ? a[SB-33 -: 16] : b[SB-33 -: 16];
            y1 = (a[SB-49 -: 16] > b[SB-49 -: 16]) ? a[SB-49 -: 16] : b[SB-49 -: 16];
            merge = {x0, x1, y0, y1, a[23:0] + b[23:0]};
        end
    endfunction
    wire [SB-1:0] e0_run = {e0_x0, e0_x1, e0_y, e0_y, e0_cnt};
    // E0 reads stats[e0_lab]; E1 has the data on st_q; E2 has it registered (e2_rd), merges the run and writes
    reg          e1_valid;
    reg [LB-1:0] e1_lab;
    reg [SB-1:0] e1_run;
    reg          e1_fresh;
    reg          e2_valid;
    reg [LB-1:0] e2_lab;
    reg [SB-1:0] e2_run;
    reg          e2_fresh;
    reg [SB-1:0] e2_rd;
    // forwarding: the writes of the two clocks before had not reached the table when this event read it (events
    // on one label one or two clocks apart: a run ending at a gap, then a one-pixel run inheriting its label)
    reg          f1_valid;
    reg [LB-1:0] f1_lab;
    reg [SB-1:0] f1_val;
    reg          f2_valid;
    reg [LB-1:0] f2_lab;
    reg [SB-1:0] f2_val;
    wire [SB-1:0] e2_base = (f1_valid && f1_lab == e2_lab) ? f1_val
                          : ((f2_valid && f2_lab == e2_lab) ? f2_val : e2_rd);
    wire [SB-1:0] e2_wval = e2_fresh ? e2_run : merge(e2_base, e2_run);

    // one write port per table (block RAM friendly): the writers are mutually exclusive in time
    wire          live      = !rst && !start;
    wire          alloc_we  = live && l0_valid && (st == S_STREAM) && alloc;
    wire          link_we   = live && act && (st == S_LINK) && (fx != ra_root);
    wire          rpp_we    = live && act && (st == S_R_PP);
    wire          par_we    = alloc_we || link_we || rpp_we;
    wire [LB-1:0] par_wa    = alloc_we ? next_lab : (link_we ? ((fx > ra_root) ? fx : ra_root) : l_idx);
    wire [LB-1:0] par_wd    = alloc_we ? next_lab : (link_we ? ((fx > ra_root) ? ra_root : fx) : par_d);
    wire          rsr_we    = live && act && (st == S_R_SR);
    wire          st_we     = (live && e2_valid) || rsr_we;
    wire [LB-1:0] st_wa     = rsr_we ? root : e2_lab;
    wire [SB-1:0] st_wd     = rsr_we ? merge(st_d, sl) : e2_wval;
    always @(posedge clk) begin
        if (par_we) parent[par_wa] <= par_wd;
        if (st_we) stats[st_wa] <= st_wd;
    end

    always @(posedge clk) begin
        if (rst) begin
            st        <= S_IDLE;
            done      <= 1'b0;
            box_valid <= 1'b0;
            e0_valid  <= 1'b0;
            e1_valid  <= 1'b0;
            e2_valid  <= 1'b0;
            c_valid   <= 1'b0;
            f1_valid  <= 1'b0;
            f2_valid  <= 1'b0;
            ph        <= 1'b0;
            overflow  <= 1'b0;
            n_labels  <= zero_l;
            next_lab  <= {{(LB-1){1'b0}}, 1'b1};
            e_cnt     <= {(EB+1){1'b0}};
        end else begin
            done      <= 1'b0;
            box_valid <= 1'b0;
            e0_valid  <= 1'b0;
            if (start) begin
                st        <= S_STREAM;
                ph        <= 1'b0;
                c_valid   <= 1'b0;
                next_lab  <= {{(LB-1){1'b0}}, 1'b1};
                e_cnt     <= {(EB+1){1'b0}};
                n_next    <= zero_l;
                overflow  <= 1'b0;
                any_edge  <= 1'b0;
            end else begin
                // ---- streaming part (L1) ----
                if (l0_valid && st == S_STREAM) begin
                    lbuf[l0_c[CB-1:0]] <= lab;
                    ne_prev  <= ne;
                    n_prev   <= nn;
                    left_lab <= lab;
                    if (l0_c == WLAST) n_next <= lbuf_q;
                    if (alloc) begin
                        if (next_lab == LMAX) overflow <= 1'b1;
                        else next_lab <= next_lab + {{(LB-1){1'b0}}, 1'b1};
                    end
                    if (l0_bit) begin
                        if (left == zero_l) begin
                            run_lab   <= lab;
                            run_x0    <= l0_c;
                            run_cnt   <= 24'd1;
                            run_fresh <= alloc;
                        end else begin
                            run_cnt <= run_cnt + 24'd1;
                        end
                    end
                    if (ev) begin
                        e0_valid <= 1'b1;
                        e0_lab   <= ev_lab;
                        e0_x0    <= ev_x0;
                        e0_x1    <= ev_x1;
                        e0_y     <= l0_r;
                        e0_cnt   <= ev_cnt;
                        e0_fresh <= ev_fresh;
                    end
                    if (frame_last) begin
                        st   <= S_WAIT;
                        wcnt <= 2'd0;
                    end
                end
                // ---- L2: the candidate edge of L1, unless it repeats the last one appended, is appended ----
                c_valid <= l0_valid && (st == S_STREAM) && edge_v;
                c_ea    <= (left != zero_l) ? left : nw;  // the edge's labels when edge_v (c_ea does not
                c_eb    <= ne;                            // depend on the line buffer's output)
                if (c_valid && !(any_edge && c_ea == last_ea && c_eb == last_eb)) begin
                    if (e_cnt == EMAX) overflow <= 1'b1;
                    else begin
                        edges[e_cnt[EB-1:0]] <= {c_ea, c_eb};
                        e_cnt <= e_cnt + {{EB{1'b0}}, 1'b1};
                    end
                    last_ea  <= c_ea;
                    last_eb  <= c_eb;
                    any_edge <= 1'b1;
                end
                e1_valid <= e0_valid;
                e1_lab   <= e0_lab;
                e1_run   <= e0_run;
                e1_fresh <= e0_fresh;
                e2_valid <= e1_valid;
                e2_lab   <= e1_lab;
                e2_run   <= e1_run;
                e2_fresh <= e1_fresh;
                e2_rd    <= st_q;
                f1_valid <= e2_valid;
                f1_lab   <= e2_lab;
                f1_val   <= e2_wval;
                f2_valid <= f1_valid;
                f2_lab   <= f1_lab;
                f2_val   <= f1_val;
                ph       <= (st == S_STREAM || st == S_IDLE) ? 1'b0 : ~ph;
                // ---- resolution, on act clocks (a table read is issued with a combinational address from
                // registers; its data is in par_d / st_d / e_d on the next act clock) ----
                if (act) case (st)
                    S_WAIT: begin
                        wcnt <= wcnt + 2'd1;
                        if (wcnt == 2'd3) begin
                            st       <= S_E_RD;
                            e_idx    <= {(EB+1){1'b0}};
                            n_labels <= next_lab;
                        end
                    end
                    S_E_RD: begin                     // reads edges[e_idx]
                        if (e_idx == e_cnt) begin
                            st    <= S_R_RD;
                            l_idx <= {{(LB-1){1'b0}}, 1'b1};
                        end else begin
                            st <= S_E_USE;
                        end
                    end
                    S_E_USE: begin                    // e_d valid; reads parent[a]
                        fx   <= e_d[2*LB-1:LB];
                        eb_s <= e_d[LB-1:0];
                        st   <= S_FA;
                    end
                    S_FA: begin                       // par_d = parent[fx]
                        if (par_d == fx) begin
                            ra_root <= fx;
                            fx      <= eb_s;          // reads parent[b]
                            st      <= S_FB;
                        end else begin
                            fx <= par_d;              // reads parent[parent[fx]]
                        end
                    end
                    S_FB: begin
                        if (par_d == fx) st <= S_LINK;
                        else fx <= par_d;
                    end
                    S_LINK: begin                     // fx = root of b, ra_root = root of a (write port below)
                        e_idx <= e_idx + {{EB{1'b0}}, 1'b1};
                        st    <= S_E_RD;
                    end
                    S_R_RD: begin                     // reads parent[l_idx]
                        if (l_idx == next_lab) begin
                            st    <= S_P_RD;
                            l_idx <= {{(LB-1){1'b0}}, 1'b1};
                        end else begin
                            st <= S_R_P;
                        end
                    end
                    S_R_P: begin                      // par_d = parent[l]; if not a root, reads parent[p]
                        if (par_d == l_idx) begin
                            l_idx <= l_idx + {{(LB-1){1'b0}}, 1'b1};
                            st    <= S_R_RD;
                        end else begin
                            st <= S_R_PP;
                        end
                    end
                    S_R_PP: begin                     // par_d = root; parent[l] <- root; reads stats[l]
                        root <= par_d;
                        st   <= S_R_SL;
                    end
                    S_R_SL: begin                     // st_d = stats[l]; reads stats[root]
                        sl <= st_d;
                        st <= S_R_SR;
                    end
                    S_R_SR: begin                     // stats[root] <- merge(stats[root], stats[l])
                        l_idx <= l_idx + {{(LB-1){1'b0}}, 1'b1};
                        st    <= S_R_RD;
                    end
                    S_P_RD: begin                     // reads parent[l_idx] and stats[l_idx]
                        if (l_idx == next_lab) st <= S_DONE;
                        else st <= S_P_CHK;
                    end
                    S_P_CHK: begin
                        if (par_d == l_idx && st_d[23:0] >= min_area) begin
                            box_valid <= 1'b1;
                            box_x0    <= st_d[SB-1 -: 16];
                            box_x1    <= st_d[SB-17 -: 16];
                            box_y0    <= st_d[SB-33 -: 16];
                            box_y1    <= st_d[SB-49 -: 16];
                            box_area  <= st_d[23:0];
                        end
                        l_idx <= l_idx + {{(LB-1){1'b0}}, 1'b1};
                        st    <= S_P_RD;
                    end
                    S_DONE: begin
                        done <= 1'b1;
                        st   <= S_IDLE;
                    end
                    default: ;
                endcase
            end
        end
    end
endmodule
