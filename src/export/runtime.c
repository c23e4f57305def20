/* The detector's step, the same arithmetic in the same order as the Rust
 * library's `Detector::step` (uio-fdi src/detection, src/observer/uio.rs):
 * the generators, the prewhitening, the test, the thresholds, the
 * hypothesis fit and the accommodation that replays the generators (and,
 * with verification, the test) from a checkpoint. Every constant is above;
 * every running value is in the caller's state. No heap, no global state. */

/* ---- the generators: z(k+1) = F z + G y + J u, r = L1 z + L2 y ---- */

/* out (+)= A x, A column-major rows x cols: the order nalgebra forms it. */
static void mul_add(double *out, int rows, const double *a, const double *x, int cols,
                    int accumulate)
{
    int i, j;
    for (j = 0; j < cols; j++) {
        const double *col = a + (long)j * rows;
        if (j == 0 && !accumulate) {
            for (i = 0; i < rows; i++) out[i] = col[i] * x[j];
        } else {
            for (i = 0; i < rows; i++) out[i] += col[i] * x[j];
        }
    }
    if (cols == 0 && !accumulate) {
        for (i = 0; i < rows; i++) out[i] = 0.0;
    }
}

static void uio_step(const uio_constants *g, double *st, double *next, const double *y,
                     const double *u, double *r)
{
    int i;
    double *z = st;
    if (st[g->nz] == 0.0) {
        mul_add(z, g->nz, g->z0, y, NY, 0);
        st[g->nz] = 1.0;
    }
    mul_add(r, g->nr, g->L1, z, g->nz, 0);
    mul_add(r, g->nr, g->L2, y, NY, 1);
    mul_add(next, g->nz, g->F, z, g->nz, 0);
    mul_add(next, g->nz, g->G, y, NY, 1);
    mul_add(next, g->nz, g->J, u, NU, 1);
    for (i = 0; i < g->nz; i++) z[i] = next[i];
}

static void generators_reset(PFX_state *s)
{
    int g;
    for (g = 0; g < NGEN; g++) {
        int i;
        double *st = s->gen + GENS[g].at;
        for (i = 0; i <= GENS[g].nz; i++) st[i] = 0.0;
    }
}

static const double *generators_step(PFX_state *s, const double *y, const double *u)
{
    int g, r = 0;
    for (g = 0; g < NGEN; g++) {
        uio_step(&GENS[g], s->gen + GENS[g].at, s->gen_next, y, u, s->r + r);
        r += GENS[g].nr;
    }
    return s->r;
}

/* ---- standardisation and prewhitening ---- */

static void whiten(PFX_test *t, const double *r, double *z)
{
    int c, i;
    for (c = 0; c < NR; c++) {
        double x, e;
        int64_t have, at;
        double *past = t->past + (long)c * AR_RING;
        if (STD_ZERO[c] || STD_ISTD[c] <= 0.0) {
            z[c] = 0.0;
            continue;
        }
        x = r[c] - STD_MEAN[c];
        have = t->std_seen < STD_AR_LEN[c] ? t->std_seen : STD_AR_LEN[c];
        e = x;
        at = t->std_head;
        for (i = 0; i < have; i++) {
            e -= STD_AR[c * AR_RING + i] * past[at];
            at = at == 0 ? AR_ORDER - 1 : at - 1;
        }
        z[c] = e * (1.0 / STD_ISTD[c]);
        if (AR_ORDER > 0) {
            int64_t next = t->std_head + 1 == AR_ORDER ? 0 : t->std_head + 1;
            past[t->std_seen == 0 ? 0 : next] = x;
        }
    }
    if (AR_ORDER > 0 && t->std_seen > 0) {
        t->std_head = t->std_head + 1 == AR_ORDER ? 0 : t->std_head + 1;
    }
    t->std_seen += 1;
}

/* ---- the test ---- */

static void test_reset(PFX_state *s)
{
    memset(&s->test, 0, sizeof s->test);
#if TEST_GLR
    memset(s->ring, 0, sizeof s->ring);
    memset(s->tring, 0, sizeof s->tring);
#endif
}

#if TEST_GLR
static double drift_stat(const PFX_state *s, int64_t i, int c, int64_t l, double floor_)
{
    const PFX_test *t = &s->test;
    double cnow = t->total[c], tnow = t->ttotal[c];
    double k = (double)(i - 1);
    int64_t nn = GLR_P + l;
    double n = (double)nn;
    double c0 = s->ring[((i - nn) & GLR_MASK) * NR + c];
    double t0 = s->tring[((i - nn) & GLR_MASK) * NR + c];
    double sx = cnow - c0;
    double stx = (tnow - t0) - k * sx;
    double tbar = -(n - 1.0) / 2.0;
    double stt = n * (n * n - 1.0) / 12.0;
    double xt = stx - tbar * sx;
    double lf = (double)l, cl, s1, st, vv, vx, vt, ux, uu, jump, b, enough, best = 0.0;
    int m_i, stage;
    cl = s->ring[((i - l) & GLR_MASK) * NR + c];
    s1 = lf;
    st = -lf * (lf - 1.0) / 2.0;
    vt = st - tbar * s1;
    ux = (cnow - cl) - s1 * sx / n - vt * xt / stt;
    uu = lf - s1 * s1 / n - vt * vt / stt;
    if (uu <= 1e-12 * lf) return 0.0;
    jump = ux * ux / uu;
    b = GLR_DRIFT[c];
    if (b <= 0.0 || jump <= floor_) return jump;
    enough = jump - floor_ / GLR_WEIGHT;
    for (stage = 0; stage < 2; stage++) {
        int count = stage == 0 ? GLR_NBEFORE : GLR_NAFTER;
        for (m_i = 0; m_i < count; m_i++) {
            int64_t m;
            double cm, tm, mf, h, hh, hx, sv;
            if (stage == 0) {
                m = l - 1 + GLR_BEFORE[m_i];
            } else {
                if (GLR_AFTER[m_i] + 2 > l) break;
                m = l - 1 - GLR_AFTER[m_i];
            }
            cm = s->ring[((i - m) & GLR_MASK) * NR + c];
            tm = s->tring[((i - m) & GLR_MASK) * NR + c];
            mf = (double)m;
            h = mf * (mf + 1.0) / 2.0;
            hh = h * (2.0 * mf + 1.0) / 3.0;
            hx = (tnow - tm) - (k - mf) * (cnow - cm);
            vt = (hh - mf * h) - tbar * h;
            vx = hx - h * sx / n - vt * xt / stt;
            vv = hh - h * h / n - vt * vt / stt;
            if (vv > 1e-12 * hh) {
                double gain;
                sv = vx / vv;
                if (sv < -b) sv = -b;
                if (sv > b) sv = b;
                gain = 2.0 * sv * vx - sv * sv * vv;
                best = gain > best ? gain : best;
                if (best >= enough) goto done;
            }
        }
    }
done:
    {
        double other = GLR_WEIGHT * (jump - best);
        return jump < other ? jump : (other != other ? jump : other);
    }
}

/* The drift statistic of channel c: the largest over the candidates, the
 * one that won at the last sample tried first (the maximum is the same in
 * any order; a high one early lets the others stop sooner). */
static double glr_drift_channel(PFX_state *s, int64_t i, int c, int n)
{
    double st = 0.0;
    int first, best, pass;
    if (n == 0) return 0.0;
    first = s->last_best[c] < n - 1 ? (int)s->last_best[c] : n - 1;
    best = first;
    for (pass = -1; pass < n; pass++) {
        double v;
        int jj = pass < 0 ? first : pass;
        if (pass >= 0 && pass == first) continue;
        v = drift_stat(s, i, c, GLR_CAND[jj].l, st);
        if (v > st) {
            st = v;
            best = jj;
        }
    }
    s->last_best[c] = best;
    return st;
}

/* The statistic of every channel: per candidate, the channels side by
 * side (the rows of the ring are contiguous), the largest delta^2/Var. */
static void glr_all(PFX_state *s, int64_t i, double *stat)
{
    int j, c, n = 0;
    const double *now = s->ring + (i & GLR_MASK) * NR;
    const int64_t h = GLR_P / 2;
    for (j = 0; j < GLR_NCAND && i >= GLR_CAND[j].l + GLR_P; j++) n++;
    for (c = 0; c < NR; c++) stat[c] = 0.0;
    if (GLR_REFERENCE == REF_DRIFT) {
        for (c = 0; c < NR; c++) {
            if (!STD_ZERO[c]) stat[c] = glr_drift_channel(s, i, c, n);
        }
        return;
    }
    for (j = 0; j < n; j++) {
        const glr_candidate *cd = &GLR_CAND[j];
        const int64_t l = cd->l, a = cd->a;
        const double *aj = s->ring + ((i - l) & GLR_MASK) * NR;
        const double *aj0 = s->ring + ((i - l - GLR_P) & GLR_MASK) * NR;
        const double *ajh = s->ring + ((i - l - h) & GLR_MASK) * NR;
        const double *aja = s->ring + ((i - (l - a)) & GLR_MASK) * NR;
        const double *ajb = s->ring + ((i - a) & GLR_MASK) * NR;
        for (c = 0; c < NR; c++) {
            double delta, v;
            if (GLR_REFERENCE == REF_LEVEL) {
                delta = (now[c] - aj[c]) * cd->inv_l - (aj[c] - aj0[c]) * (1.0 / (double)GLR_P);
            } else if (GLR_REFERENCE == REF_EXTRAPOLATED) {
                double post = (now[c] - aj[c]) * cd->inv_l;
                double mb = (aj[c] - ajh[c]) * (1.0 / (double)h);
                double ma = (ajh[c] - aj0[c]) * (1.0 / (double)h);
                delta = post - mb - (mb - ma) * cd->ext;
            } else {
                double ma = (ajh[c] - aj0[c]) * (1.0 / (double)h);
                double mb = (aj[c] - ajh[c]) * (1.0 / (double)h);
                double m1 = (aja[c] - aj[c]) * cd->inv_a;
                double m2 = (now[c] - ajb[c]) * cd->inv_a;
                double post = m1 + (m2 - m1) * cd->u;
                delta = post - (1.5 * mb - 0.5 * ma);
            }
            v = delta * delta * cd->inv_var;
            stat[c] = v > stat[c] ? v : stat[c];
        }
    }
    for (c = 0; c < NR; c++) {
        if (STD_ZERO[c]) stat[c] = 0.0;
    }
}
#endif

static void test_step(PFX_state *s, const double *r, double *stat)
{
    PFX_test *t = &s->test;
    int c;
    whiten(t, r, t->z);
#if TEST_GLR
    {
        double k = (double)t->seen;
        int64_t i;
        for (c = 0; c < NR; c++) t->total[c] += t->z[c];
        if (GLR_REFERENCE == REF_DRIFT) {
            for (c = 0; c < NR; c++) t->ttotal[c] += k * t->z[c];
        }
        t->seen += 1;
        i = t->seen;
        for (c = 0; c < NR; c++) s->ring[(i & GLR_MASK) * NR + c] = t->total[c];
        if (GLR_REFERENCE == REF_DRIFT) {
            for (c = 0; c < NR; c++) s->tring[(i & GLR_MASK) * NR + c] = t->ttotal[c];
        }
        glr_all(s, i, stat);
    }
#else
    for (c = 0; c < NR; c++) {
        if (STD_ZERO[c]) {
            stat[c] = 0.0;
        } else {
            double up = t->up[c] + t->z[c] - CUSUM_DRIFT;
            double down = t->down[c] - t->z[c] - CUSUM_DRIFT;
            t->up[c] = up > 0.0 ? up : 0.0;
            t->down[c] = down > 0.0 ? down : 0.0;
            stat[c] = t->up[c] > t->down[c] ? t->up[c] : t->down[c];
        }
    }
#endif
}

/* ---- the hypothesis fit's history ---- */

static void history_push(PFX_state *s, const double *v)
{
    memcpy(s->hist + s->hist_head * NR, v, NR * sizeof(double));
    s->hist_head = s->hist_head + 1 == HIST ? 0 : s->hist_head + 1;
    s->hist_len = s->hist_len + 1 < HIST ? s->hist_len + 1 : HIST;
}

#if HAVE_SIGNATURES
static int64_t history_copy(PFX_state *s)
{
    int64_t i, start = (s->hist_head + HIST - s->hist_len) % HIST;
    for (i = 0; i < s->hist_len; i++) {
        memcpy(s->fit + i * NR, s->hist + ((start + i) % HIST) * NR, NR * sizeof(double));
    }
    return s->hist_len;
}
#endif

/* ---- the hypothesis fit ---- */

#if HAVE_SIGNATURES
static void reference_line(double sy, double sxy, double *mean, double *slope)
{
    double pf = (double)ISO_P, sxx = pf * (pf * pf - 1.0) / 12.0;
    *slope = ISO_REFERENCE == REF_LEVEL ? 0.0 : sxy / sxx;
    *mean = sy / pf;
}

static void reference_sums(const double *fit, int64_t first, int c, double *sy, double *sxy)
{
    double xm = ((double)ISO_P - 1.0) / 2.0, a = 0.0, b = 0.0;
    int64_t x;
    for (x = 0; x < ISO_P; x++) {
        double v = fit[(first + x) * NR + c];
        a += v;
        b += ((double)x - xm) * v;
    }
    *sy = a;
    *sxy = b;
}

static PFX_diagnosis fit(PFX_state *s, int64_t have, int64_t alarm_k, int64_t now)
{
    PFX_diagnosis best;
    const double *hist = s->fit;
    double pf = (double)ISO_P, xm = (pf - 1.0) / 2.0;
    int64_t lag, prev_first = -1;
    best.alarm_k = alarm_k;
    best.decided_k = now;
    best.sensor = -1;
    best.ramp = 0;
    best.size = 0.0;
    best.onset_k = alarm_k;
    best.gain = 0.0;
    best.model_change = 0;
    for (lag = 0; lag <= ISO_MAX_LAG; lag++) {
        int64_t t0, len, back_ref, first;
        int c, v;
        const double *post;
        if (lag > alarm_k) break;
        t0 = alarm_k - lag;
        len = now - t0 + 1;
        back_ref = now - t0 + ISO_P;
        if (len > SIG_LEN || back_ref >= have) break;
        first = have - 1 - back_ref;
        if (prev_first == first + 1) {
            for (c = 0; c < NR; c++) {
                double enter = hist[first * NR + c], leave = hist[(first + ISO_P) * NR + c];
                s->sum_y[c] += enter - leave;
                s->sum_xy[c] += (-1.0 - xm) * enter - (pf - 1.0 - xm) * leave + s->sum_y[c];
            }
        } else {
            for (c = 0; c < NR; c++) reference_sums(hist, first, c, &s->sum_y[c], &s->sum_xy[c]);
        }
        prev_first = first;
        post = hist + (first + ISO_P) * NR;
        /* Four responses side by side: four independent sums, each in
         * the order it would run alone. */
        for (v = 0; v + 4 <= NRESP; v += 4) {
            const double *w0 = RESP_V + (long)v * SIG_LEN * NR, *w1 = w0 + SIG_LEN * NR;
            const double *w2 = w1 + SIG_LEN * NR, *w3 = w2 + SIG_LEN * NR;
            double a0 = -0.0, a1 = -0.0, a2 = -0.0, a3 = -0.0;
            int64_t j;
            for (j = 0; j < len * NR; j++) {
                a0 += post[j] * w0[j];
                a1 += post[j] * w1[j];
                a2 += post[j] * w2[j];
                a3 += post[j] * w3[j];
            }
            s->dots[v] = a0;
            s->dots[v + 1] = a1;
            s->dots[v + 2] = a2;
            s->dots[v + 3] = a3;
        }
        for (; v < NRESP; v++) {
            const double *w = RESP_V + (long)v * SIG_LEN * NR;
            double acc = -0.0;
            int64_t j;
            for (j = 0; j < len * NR; j++) acc += post[j] * w[j];
            s->dots[v] = acc;
        }
        for (v = 0; v < NRESP; v++) {
            const double *s0 = RESP_S0 + (long)v * (SIG_LEN + 1) * NR;
            const double *s1 = RESP_S1 + (long)v * (SIG_LEN + 1) * NR;
            double b = RESP_ENERGY[(long)v * (SIG_LEN + 1) + len], a, gain;
            if (b <= 1e-300) continue;
            a = s->dots[v];
            for (c = 0; c < NR; c++) {
                double mean, slope;
                reference_line(s->sum_y[c], s->sum_xy[c], &mean, &slope);
                a -= (mean + slope * (pf - xm)) * s0[len * NR + c] + slope * s1[len * NR + c];
            }
            gain = a * a / b;
            if (gain > best.gain) {
                best.sensor = v / NSHAPES;
                best.ramp = RESP_RAMP[v];
                best.size = a / b;
                best.onset_k = t0;
                best.gain = gain;
            }
        }
    }
    if (best.gain < ISO_MIN_GAIN) best.sensor = -1;
    return best;
}

#endif

/* ---- the core: test, thresholds, episodes, diagnoses ---- */

static void quiet_alarms(PFX_state *s, int new_episode)
{
    int c;
    for (c = 0; c < NR; c++) {
        s->above[c] = 0;
        s->alarm[c] = 0;
        s->started[c] = 0;
    }
    s->starts = 0;
    s->episode = 0;
    s->pending = -1;
    if (new_episode) s->last_alarm = -1;
}

static void core_restart(PFX_state *s)
{
    test_reset(s);
    quiet_alarms(s, 0);
    s->hist_len = 0;
    s->hist_head = 0;
    s->since_start = 0;
}

static int rule_update(PFX_state *s)
{
    int c, starts = 0;
    for (c = 0; c < NR; c++) {
        double h = RULE_THRESHOLD[c];
        s->started[c] = 0;
        if (s->alarm[c]) {
            if (s->stat[c] <= RULE_RELEASE * h) {
                s->alarm[c] = 0;
                s->above[c] = 0;
            }
        } else if (s->stat[c] > h) {
            s->above[c] += 1;
            if (s->above[c] >= RULE_DEBOUNCE) {
                s->alarm[c] = 1;
                s->started[c] = 1;
                starts += 1;
            }
        } else {
            s->above[c] = 0;
        }
    }
    s->starts = starts;
    return starts > 0;
}

static void core_step(PFX_state *s, const double *r)
{
    int64_t k = s->next_k;
    int live, c, any = 0;
    s->next_k += 1;
    test_step(s, r, s->stat);
    history_push(s, s->test.z);
    live = s->since_start >= SETTLE;
    s->since_start += 1;
    s->out_k = k;
    s->diagnosed = 0;
    if (live) {
        int started = rule_update(s);
        int quiet = s->last_alarm < 0 || k > s->last_alarm + ISO_WINDOW;
        s->episode = started && quiet;
        if (s->episode && s->pending < 0) {
            s->pending = k;
            for (c = 0; c < NR; c++) s->episode_ch[c] = 0;
        }
        for (c = 0; c < NR; c++) {
            s->episode_ch[c] |= s->started[c];
            any |= s->alarm[c];
        }
        if (any) s->last_alarm = k;
    } else {
        for (c = 0; c < NR; c++) s->started[c] = 0;
        s->starts = 0;
        s->episode = 0;
    }
    if (s->pending >= 0 && k >= s->pending + ISO_WINDOW) {
        int64_t alarm_k = s->pending;
        s->pending = -1;
        s->diagnosed = 1;
#if HAVE_SIGNATURES
        {
            int64_t have = history_copy(s);
            s->diagnosis = fit(s, have, alarm_k, k);
        }
#else
        s->diagnosis.alarm_k = alarm_k;
        s->diagnosis.decided_k = k;
        s->diagnosis.sensor = -1;
        s->diagnosis.ramp = 0;
        s->diagnosis.size = 0.0;
        s->diagnosis.onset_k = alarm_k;
        s->diagnosis.gain = 0.0;
        s->diagnosis.model_change = 0;
#endif
    }
}

/* ---- accommodation: checkpoints and replay ---- */

#if ACCOMMODATE
static void replay_checkpoint(PFX_state *s, int64_t k)
{
    int slot;
    int64_t oldest = k;
    if (k % SPAN != 0) return;
    slot = (int)((k / SPAN) % 2);
    memcpy(s->cp_gen + slot * GEN_STATE, s->gen, sizeof(double) * GEN_STATE);
    s->cp_test[slot] = s->test;
    s->cp_test_ok[slot] = REWINDABLE;
    s->cp_k[slot] = k;
    if (s->cp_k[0] >= 0 && s->cp_k[0] < oldest) oldest = s->cp_k[0];
    if (s->cp_k[1] >= 0 && s->cp_k[1] < oldest) oldest = s->cp_k[1];
    if (oldest > s->base) s->base = oldest;
}

static double *replay_row(PFX_state *s, int64_t j)
{
    return s->rows + (j % ROWS_CAP) * (NY + NU);
}

static double correction(const PFX_diagnosis *d, int64_t j)
{
    return d->ramp ? d->size * (double)(j - d->onset_k) * DT : d->size;
}

/* Go back to the last checkpoint at or before the onset and feed the
 * samples up to k again with `sign` x the correction removed from the
 * sensor: -1 if no checkpoint reaches back, else whether the test was
 * replayed too. */
static int replay_rewind(PFX_state *s, int64_t k, const PFX_diagnosis *d, double sign)
{
    int slot = -1, i, test;
    int64_t from, j;
    for (i = 0; i < 2; i++) {
        if (s->cp_k[i] >= 0 && s->cp_k[i] <= d->onset_k && (slot < 0 || s->cp_k[i] > s->cp_k[slot]))
            slot = i;
    }
    if (slot < 0) return -1;
    from = s->cp_k[slot];
    memcpy(s->gen, s->cp_gen + slot * GEN_STATE, sizeof(double) * GEN_STATE);
    test = s->cp_test_ok[slot];
    if (test) {
        s->test = s->cp_test[slot];
        s->hist_len = 0;
        s->hist_head = 0;
    }
    for (j = from; j < k; j++) {
        double *row = replay_row(s, j);
        const double *res;
        if (j > from && j % SPAN == 0) {
            int sl = (int)((j / SPAN) % 2);
            memcpy(s->cp_gen + sl * GEN_STATE, s->gen, sizeof(double) * GEN_STATE);
            s->cp_test_ok[sl] = test && REWINDABLE;
            if (s->cp_test_ok[sl]) s->cp_test[sl] = s->test;
            s->cp_k[sl] = j;
        }
        if (j >= d->onset_k) row[d->sensor] -= sign * correction(d, j);
        res = generators_step(s, row, row + NY);
        if (test) {
            test_step(s, res, s->stat);
            history_push(s, s->test.z);
        }
    }
    return test;
}

static void unexplained(PFX_state *s, PFX_diagnosis d)
{
    int c, any = 0, model = d.model_change;
    if (!REWINDABLE) return;
    for (c = 0; c < NR; c++) any |= s->episode_ch[c];
    if (!model && any) {
        model = 1;
        for (c = 0; c < NR; c++) {
            if (s->episode_ch[c] && !MODEL_CHANNEL[c]) model = 0;
        }
    }
    d.sensor = -1;
    d.model_change = model;
    s->diagnosis = d;
}

static void accommodate(PFX_state *s, PFX_diagnosis d)
{
    int c, persists = 0, rewound;
    for (c = 0; c < NR; c++) persists |= s->alarm[c];
    if (!(d.sensor >= 0 && d.sensor < NY && (persists || !REWINDABLE))) {
        unexplained(s, d);
        return;
    }
    rewound = replay_rewind(s, s->k, &d, 1.0);
    if (rewound == 1) {
        int quiet = 1;
        for (c = 0; c < NR; c++) {
            if (!DISCOUNTED[c] && !(s->stat[c] <= RULE_THRESHOLD[c])) quiet = 0;
        }
        if (!quiet) {
            replay_rewind(s, s->k, &d, -1.0);
            unexplained(s, d);
            return;
        }
    }
    if (rewound < 0) generators_reset(s);
    if (!d.ramp) {
        s->bias_step[d.sensor] += d.size;
    } else {
        if (s->bias_slope[d.sensor] != 0.0) {
            s->bias_step[d.sensor] += s->bias_slope[d.sensor]
                                      * ((double)d.onset_k - (double)s->bias_from[d.sensor]) * DT;
        }
        s->bias_slope[d.sensor] += d.size;
        s->bias_from[d.sensor] = d.onset_k;
    }
    if (rewound == 1) {
        quiet_alarms(s, 1);
    } else {
        core_restart(s);
    }
}
#endif

/* ---- the interface ---- */

void PFX_reset(PFX_state *s)
{
    int i;
    generators_reset(s);
    core_restart(s);
    s->next_k = 0;
    s->out_k = 0;
    s->diagnosed = 0;
    s->last_alarm = -1;
    for (i = 0; i < NR; i++) s->episode_ch[i] = 0;
#if TEST_GLR
    for (i = 0; i < NR; i++) s->last_best[i] = 0;
#endif
    for (i = 0; i < NY; i++) {
        s->bias_step[i] = 0.0;
        s->bias_slope[i] = 0.0;
        s->bias_from[i] = 0;
    }
    s->k = 0;
    s->base = 0;
    s->cp_k[0] = -1;
    s->cp_k[1] = -1;
}

void PFX_init(PFX_state *s)
{
    memset(s, 0, sizeof *s);
    PFX_reset(s);
}

size_t PFX_state_size(void)
{
    return sizeof(PFX_state);
}

int PFX_step(PFX_state *s, const double y[UPFX_NY], const double u[UPFX_NU], PFX_output *out)
{
    int i;
    const double *r;
    for (i = 0; i < NY; i++) {
        if (!(y[i] - y[i] == 0.0)) return UPFX_BAD_INPUT;
    }
    for (i = 0; i < NU; i++) {
        if (!(u[i] - u[i] == 0.0)) return UPFX_BAD_INPUT;
    }
    for (i = 0; i < NY; i++) {
        double ramp = 0.0;
        if (s->bias_slope[i] != 0.0 && s->k >= s->bias_from[i]) {
            ramp = s->bias_slope[i] * (double)(s->k - s->bias_from[i]) * DT;
        }
        s->y[i] = y[i] - s->bias_step[i] - ramp;
    }
#if ACCOMMODATE
    replay_checkpoint(s, s->k);
    memcpy(replay_row(s, s->k), s->y, NY * sizeof(double));
    memcpy(replay_row(s, s->k) + NY, u, NU * sizeof(double));
#endif
    r = generators_step(s, s->y, u);
    memcpy(out->residual, r, NR * sizeof(double));
    s->k += 1;
    core_step(s, r);
#if ACCOMMODATE
    if (s->diagnosed) accommodate(s, s->diagnosis);
#endif
    out->k = s->out_k;
    out->starts = s->starts;
    out->episode = s->episode;
    out->any_alarm = 0;
    for (i = 0; i < NR; i++) {
        out->alarm[i] = s->alarm[i];
        out->started[i] = s->started[i];
        out->any_alarm |= s->alarm[i];
        out->statistic[i] = s->stat[i];
    }
    out->diagnosed = s->diagnosed;
    out->diagnosis = s->diagnosis;
    return UPFX_OK;
}
