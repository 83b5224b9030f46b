// Weight calculator + match check (paper Fig. 8, eqs. 1, 2, 6, 7), combinational.
// Match (eq. 1): (X - m_k)^2 <= D^2 s_k^2, in Q.16: |xs - m_k|^2 <= (d2 * v_k) << 8. The matched Gaussian is the
// matching one of largest weight (ties: lowest k). Matched: w_k <- round((1-aw) w_k) + aw for k = best,
// round((1-aw) w_k) for the others (Q1.15, round half up, saturated to 16 bits). No match: the smallest weight
// (ties: highest k) becomes (w0, X, s0^2), the others unchanged.
module bg_weight_calculator #(
    parameter K = 3
) (
    input  wire [48*K-1:0] model,
    input  wire [15:0]     xs,        // X in Q8.8
    input  wire [15:0]     aw,        // alpha_w, Q1.15
    input  wire [15:0]     w0,        // Q1.15
    input  wire [15:0]     s0,        // Q12.4
    input  wire [7:0]      d2,        // D^2, Q4.4
    output reg  [16*K-1:0] wu,        // updated (not yet normalised) weights
    output reg  [16*K-1:0] mo,        // means after the no-match replacement (Q8.8)
    output reg  [16*K-1:0] vo,        // variances after the no-match replacement (Q12.4)
    output reg             matched,
    output reg  [2:0]      best,
    output reg  [15:0]     w_best,    // weight of the matched Gaussian before the update
    output reg  [16:0]     d_best,    // xs - m_best, signed
    output reg  [31:0]     sq_best,   // (xs - m_best)^2, Q16.16
    output reg  [19:0]     wsum       // sum of wu
);
    reg  [K-1:0]  match;
    reg  [16:0]   dk;
    reg  [15:0]   ak;
    reg  [31:0]   sq;
    reg  [31:0]   thr;
    reg  [15:0]   wk;
    reg  [15:0]   bw;
    reg  [2:0]    low;
    reg  [15:0]   lw;
    reg  [31:0]   dec;
    reg  [16:0]   upd;
    reg  [31:0]   sq_all [0:7];
    reg  [16:0]   d_all  [0:7];
    integer k;
    always @* begin
        dk      = 17'd0;
        ak      = 16'd0;
        sq      = 32'd0;
        thr     = 32'd0;
        wk      = 16'd0;
        dec     = 32'd0;
        upd     = 17'd0;
        match   = {K{1'b0}};
        matched = 1'b0;
        best    = 3'd0;
        bw      = 16'd0;
        for (k = 0; k < 8; k = k + 1) begin
            sq_all[k] = 32'd0;
            d_all[k]  = 17'd0;
        end
        for (k = 0; k < K; k = k + 1) begin
            dk  = {1'b0, xs} - {1'b0, model[48*k+16 +: 16]};
            ak  = dk[16] ? 16'd0 - dk[15:0] : dk[15:0];
            sq  = {16'd0, ak} * {16'd0, ak};
            thr = ({8'd0, d2} * {16'd0, model[48*k+32 +: 16]}) << 8;
            match[k]  = (sq <= thr);
            sq_all[k] = sq;
            d_all[k]  = dk;
            wk = model[48*k +: 16];
            if (match[k] && (!matched || wk > bw)) begin
                matched = 1'b1;
                best    = k[2:0];
                bw      = wk;
            end
        end
        low = 3'd0;
        lw  = model[15:0];
        for (k = 1; k < K; k = k + 1) begin
            if (model[48*k +: 16] <= lw) begin
                low = k[2:0];
                lw  = model[48*k +: 16];
            end
        end
        wsum = 20'd0;
        for (k = 0; k < K; k = k + 1) begin
            mo[16*k +: 16] = model[48*k+16 +: 16];
            vo[16*k +: 16] = model[48*k+32 +: 16];
            if (matched) begin
                dec = {16'd0, model[48*k +: 16]} * (32'd32768 - {16'd0, aw}) + 32'd16384;
                upd = {1'b0, dec[30:15]} + ((k[2:0] == best) ? {1'b0, aw} : 17'd0);
                wu[16*k +: 16] = upd[16] ? 16'hFFFF : upd[15:0];
            end else if (k[2:0] == low) begin
                wu[16*k +: 16] = w0;
                mo[16*k +: 16] = xs;
                vo[16*k +: 16] = s0;
            end else begin
                wu[16*k +: 16] = model[48*k +: 16];
            end
            wsum = wsum + {4'd0, wu[16*k +: 16]};
        end
        w_best  = bw;
        d_best  = d_all[best];
        sq_best = sq_all[best];
    end
    // bits of the decay product above Q1.15 and the low rounding bits are dropped by design
    wire unused_dec = ^{dec[31], dec[14:0]};
endmodule
