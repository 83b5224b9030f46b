// Weight calculator + match check (paper Fig. 8, eqs. 1, 2, 6, 7), pipelined: the outputs belong to the inputs of
// LAT = 4 clocks before (free-running, no enable; the caller delays its side data by the same amount).
// Match (eq. 1): (X - m_k)^2 <= D^2 s_k^2, in Q.16: |xs - m_k|^2 <= (d2 * v_k) << 8. The matched Gaussian is the
// matching one of largest weight (ties: lowest k). Matched: w_k <- round((1-aw) w_k) + aw for k = best,
// round((1-aw) w_k) for the others (Q1.15, round half up, saturated to 16 bits). No match: the smallest weight
// (ties: highest k) becomes (w0, X, s0^2), the others unchanged.
// Stages (one carry chain or one multiplier each, for the clock): P1 xs - m_k, D^2 s_k^2, the weight decay
// product, the pairwise weight comparisons; P2 (xs - m_k)^2; P3 match bits, the matched and the smallest Gaussian
// (one-hot, from the precomputed comparisons), the matched weight + aw; P4 the updated weights, their sum, the
// replacement of the smallest on no match, the matched Gaussian's (xs - m) and (xs - m)^2.
module bg_weight_calculator #(
    parameter K = 3
) (
    input  wire            clk,
    input  wire [48*K-1:0] model,
    input  wire [15:0]     xs,        // X in Q8.8
    input  wire [15:0]     aw,        // alpha_w, Q1.15 (static)
    input  wire [15:0]     w0,        // Q1.15 (static)
    input  wire [15:0]     s0,        // Q12.4 (static)
    input  wire [7:0]      d2,        // D^2, Q4.4 (static)
    output reg  [16*K-1:0] wu,        // updated (not yet normalised) weights
    output reg  [16*K-1:0] mo,        // means after the no-match replacement (Q8.8)
    output reg  [16*K-1:0] vo,        // variances after the no-match replacement (Q12.4)
    output reg             matched,
    output reg  [2:0]      best,
    output reg  [15:0]     w_best,    // weight of the matched Gaussian before the update (0 without a match)
    output reg  [16:0]     d_best,    // xs - m_best, signed (of k = 0 without a match)
    output reg  [31:0]     sq_best,   // (xs - m_best)^2, Q16.16 (of k = 0 without a match)
    output reg  [19:0]     wsum       // sum of wu
);
    localparam MW = 48 * K;
    // one loop variable per always block (a shared one has conflicting drivers in synthesis)
    integer k1, j1, k2, k3, j3, k3r, k4, k4r;

    // ---- P1 ----
    reg  [MW-1:0]    p1_model;
    reg  [15:0]      p1_xs;
    reg  [17*K-1:0]  p1_d;            // xs - m_k, signed
    reg  [32*K-1:0]  p1_thr;          // (d2 * v_k) << 8
    reg  [16*K-1:0]  p1_wd;           // round((1 - aw) w_k)
    reg  [K*K-1:0]   p1_beat;         // [K*k + j]: w_k wins against w_j as the matched one (> for j < k, >= j > k)
    reg  [K*K-1:0]   p1_under;        // [K*k + j]: w_k loses against w_j as the smallest (<= for j < k, < j > k)
    reg  [31:0]      dec;
    reg  [17*K-1:0]  d_c;
    reg  [32*K-1:0]  thr_c;
    reg  [16*K-1:0]  wd_c;
    reg  [K*K-1:0]   beat_c;
    reg  [K*K-1:0]   under_c;
    always @* begin
        dec = 32'd0;
        for (k1 = 0; k1 < K; k1 = k1 + 1) begin
            d_c[17*k1 +: 17]   = {1'b0, xs} - {1'b0, model[48*k1+16 +: 16]};
            thr_c[32*k1 +: 32] = ({8'd0, d2} * {16'd0, model[48*k1+32 +: 16]}) << 8;
            dec = {16'd0, model[48*k1 +: 16]} * (32'd32768 - {16'd0, aw}) + 32'd16384;
            wd_c[16*k1 +: 16]  = dec[30:15];
            for (j1 = 0; j1 < K; j1 = j1 + 1) begin
                beat_c[K*k1 + j1]  = (j1 < k1) ? (model[48*k1 +: 16] > model[48*j1 +: 16])
                                               : (model[48*k1 +: 16] >= model[48*j1 +: 16]);
                under_c[K*k1 + j1] = (j1 < k1) ? (model[48*k1 +: 16] <= model[48*j1 +: 16])
                                               : (model[48*k1 +: 16] < model[48*j1 +: 16]);
            end
        end
    end
    always @(posedge clk) begin
        p1_model <= model;
        p1_xs    <= xs;
        p1_d     <= d_c;
        p1_thr   <= thr_c;
        p1_wd    <= wd_c;
        p1_beat  <= beat_c;
        p1_under <= under_c;
    end

    // ---- P2 ----
    reg  [MW-1:0]    p2_model;
    reg  [15:0]      p2_xs;
    reg  [17*K-1:0]  p2_d;
    reg  [32*K-1:0]  p2_sq;
    reg  [32*K-1:0]  p2_thr;
    reg  [16*K-1:0]  p2_wd;
    reg  [K*K-1:0]   p2_beat;
    reg  [K*K-1:0]   p2_under;
    reg  signed [33:0] sq_s;
    reg  [32*K-1:0]  sq_c;
    always @* begin
        sq_s = 34'sd0;
        for (k2 = 0; k2 < K; k2 = k2 + 1) begin
            sq_s = $signed(p1_d[17*k2 +: 17]) * $signed(p1_d[17*k2 +: 17]);   // = |xs - m|^2 < 2^32
            sq_c[32*k2 +: 32] = sq_s[31:0];
        end
    end
    always @(posedge clk) begin
        p2_model <= p1_model;
        p2_xs    <= p1_xs;
        p2_d     <= p1_d;
        p2_sq    <= sq_c;
        p2_thr   <= p1_thr;
        p2_wd    <= p1_wd;
        p2_beat  <= p1_beat;
        p2_under <= p1_under;
    end

    // ---- P3 ----
    reg  [K-1:0]     match;
    reg  [K-1:0]     best_oh;
    reg  [K-1:0]     low_oh;
    reg              win;
    reg              lose;
    reg  [MW-1:0]    p3_model;
    reg  [15:0]      p3_xs;
    reg  [17*K-1:0]  p3_d;
    reg  [32*K-1:0]  p3_sq;
    reg  [16*K-1:0]  p3_wd;
    reg  [17*K-1:0]  p3_wa;           // round((1 - aw) w_k) + aw (17 bits, saturated in P4)
    reg  [K-1:0]     p3_best_oh;
    reg  [K-1:0]     p3_low_oh;
    reg              p3_matched;
    always @* begin
        win  = 1'b0;
        lose = 1'b0;
        for (k3 = 0; k3 < K; k3 = k3 + 1)
            match[k3] = (p2_sq[32*k3 +: 32] <= p2_thr[32*k3 +: 32]);
        for (k3 = 0; k3 < K; k3 = k3 + 1) begin
            win  = match[k3];
            lose = 1'b1;
            for (j3 = 0; j3 < K; j3 = j3 + 1) begin
                if (j3 != k3) begin
                    win  = win && (!match[j3] || p2_beat[K*k3 + j3]);
                    lose = lose && p2_under[K*k3 + j3];
                end
            end
            best_oh[k3] = win;
            low_oh[k3]  = lose;
        end
    end
    always @(posedge clk) begin
        p3_model   <= p2_model;
        p3_xs      <= p2_xs;
        p3_d       <= p2_d;
        p3_sq      <= p2_sq;
        p3_wd      <= p2_wd;
        p3_best_oh <= best_oh;
        p3_low_oh  <= low_oh;
        p3_matched <= |match;
        for (k3r = 0; k3r < K; k3r = k3r + 1)
            p3_wa[17*k3r +: 17] <= {1'b0, p2_wd[16*k3r +: 16]} + {1'b0, aw};
    end

    // ---- P4 (outputs) ----
    reg  [16*K-1:0] wu_c;
    reg  [19:0]     sum_c;
    reg  [2:0]      best_c;
    reg  [15:0]     wb_c;
    reg  [16:0]     db_c;
    reg  [31:0]     sqb_c;
    always @* begin
        sum_c  = 20'd0;
        best_c = 3'd0;
        wb_c   = 16'd0;
        db_c   = p3_d[16:0];
        sqb_c  = p3_sq[31:0];
        for (k4 = 0; k4 < K; k4 = k4 + 1) begin
            if (p3_matched) begin
                if (p3_best_oh[k4])
                    wu_c[16*k4 +: 16] = p3_wa[17*k4 + 16] ? 16'hFFFF : p3_wa[17*k4 +: 16];
                else
                    wu_c[16*k4 +: 16] = p3_wd[16*k4 +: 16];
            end else if (p3_low_oh[k4]) begin
                wu_c[16*k4 +: 16] = w0;
            end else begin
                wu_c[16*k4 +: 16] = p3_model[48*k4 +: 16];
            end
            sum_c = sum_c + {4'd0, wu_c[16*k4 +: 16]};
            if (p3_best_oh[k4]) begin
                best_c = k4[2:0];
                wb_c   = p3_model[48*k4 +: 16];
                db_c   = p3_d[17*k4 +: 17];
                sqb_c  = p3_sq[32*k4 +: 32];
            end
        end
    end
    always @(posedge clk) begin
        wu      <= wu_c;
        wsum    <= sum_c;
        matched <= p3_matched;
        best    <= best_c;
        w_best  <= wb_c;
        d_best  <= db_c;
        sq_best <= sqb_c;
        for (k4r = 0; k4r < K; k4r = k4r + 1) begin
            mo[16*k4r +: 16] <= (!p3_matched && p3_low_oh[k4r]) ? p3_xs : p3_model[48*k4r+16 +: 16];
            vo[16*k4r +: 16] <= (!p3_matched && p3_low_oh[k4r]) ? s0 : p3_model[48*k4r+32 +: 16];
        end
    end
    // bits of the decay product above Q1.15 and the low rounding bits, and the square's sign bits, are dropped by
    // design
    wire unused_bits = ^{dec[31], dec[14:0], sq_s[33:32]};
endmodule
