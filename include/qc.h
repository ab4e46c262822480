/*
 * qc.h - quality checks that decide whether one impact record is usable.
 *
 * Pure functions over one record: overload (clipping), a second pulse on
 * the hammer channel, and a second impact found from the responses alone
 * (with qcsub.h).
 * They do not decide the verdict (verdict.c combines them) and never
 * allocate.
 *
 * A second impact without a force channel. A rebound's force f(t) + a f(t - tau)
 * makes every response x(t) + a x(t - tau). Each response channel is
 * whitened by a linear predictor spanning 0.625 ms (16 taps at 25.6 kHz, 32
 * at 51.2), fitted by Burg's method (no window) to the free decay from 1.2
 * ms after the trigger (a heavily damped mode, gone 2 ms after, must be in
 * it, or its decay reads as a second impact), for 20 ms, then refitted
 * without any burst of its error (a rebound inside the fit window is not
 * free decay) (lpc.h). A mode damped at 3 to 5 % is gone 2 to 3 ms into
 * those 20 ms, so it weighs little in the fit and rings on in the error,
 * where at 1 ms it read as a rebound; so at 51.2 kHz a second predictor of
 * 0.31 ms (16 taps) is fitted the same way to the first 10 ms of the
 * first one's error, and the two act as one (their convolution): the
 * false positives of docs/qc-map.md at 51.2 kHz went from 7 to 0 of 1080.
 * At 25.6 kHz the same span is 8 taps, which biased the ratio of a 0.3
 * rebound 1 ms after a 0.25 ms contact to 0.17-0.19 (test_qc), so there
 * it is used only where it halves the first stage's error or better
 * (QC_LPC2_GAIN: on qcmap's clean hits at 0.3 % noise, 1.1 to 1.2 on
 * average, up to 2.4, but up to 9.7 with a damped mode): false positives
 * at 25.6 kHz 13 -> 6 of 1080, a cell at 1.5 ms lost. The predictor
 * annihilates the modes, so each contact stands out of the error as a
 * short spike, the same shape each time.
 * The template is the first 1 ms of error from the first spike (the
 * first, within 1 ms of the trigger, where the channels' error energy
 * over their noise, summed, reaches half its
 * largest), with its samples within 3 noise deviations zeroed; a channel
 * whose template is then empty (its first spike is all noise: a sensor
 * that saw nothing) is left out. It is correlated with the error at every
 * later lag, all channels at once, each weighted by its template's energy
 * over its noise, because a second impact is common to the channels and
 * noise is not. A lag is a double hit when:
 *   - the amplitude ratio (the correlation over the template's energy) is
 *     above QC_RATIO;
 *   - the shape (its cosine with the window) is above QC_SHAPE;
 *   - z (the correlation over the deviation the error 2 ms around it gives,
 *     the quieter side, never below the noise floor) is above QC_MIN_Z.
 * The stored score is the least of the three over its limit: a double hit
 * above 1. Lags start 1 ms after the first spike's onset, less one frame
 * (QC_LAG_SLACK: where within its frame each contact began): from three
 * frames before, a soft tip's own error, still ringing at 0.9 ms, read
 * as a rebound (8 of the map's 28 false positives then). A soft tip's contact
 * ends inside that first millisecond, and its end shows in the error as a
 * second edge, which the template holds.
 *
 * The spike alone is weak evidence at 1 % noise (a 0.3 rebound stands 4 to
 * 6 deviations out), so when the spike test finds nothing, a second one
 * looks at the whole rebound: the modal subspace test (qcsub.h). Whitened
 * by a predictor four times as long (2.5 ms), each window of 5 ms before
 * and after a lag is cleared of what the first impact's modes explain, and
 * what is left is matched against the first impact's response: a rebound
 * makes every mode jump in amplitude and phase, which a clean decay never
 * does. It needs a window before the lag past the first contact (0.75
 * ms after its onset), so it takes lags from 1 ms; up to 3 ms that window
 * is 0.25 to 2 ms long (its power grows with it, in steps of 0.25 ms),
 * and the long predictor is fitted there on all of the decay, bursts and
 * all: fitted without them it left a mode damped at 3 to 5 % ringing, a
 * jump at every short lag (with lags from 1.5 ms, false positives at 51.2
 * kHz, 1 % noise: 0 -> 4 of 360 clean hits of qcmap). From 3 ms on, where
 * that mode is gone, the fit leaves the bursts out again. Where the spike
 * stands far out of the noise (a QC_SUB_AMP rebound would be QC_SUB_Z
 * deviations out, four times the limit) the second is not run: from 3 ms
 * on the spike test then misses nothing it would find. A double hit is
 * either test's; the stored statistics are those of the test that found
 * it, or, when neither did, of the one whose score came closer. What this
 * resolves, tip by tip and noise by noise, is measured in docs/qc-map.md
 * (make qcmap).
 *
 * Invariant: the checks read the raw, unwindowed record, so a force window
 * can never hide a second hit.
 */
#ifndef IMPACTD_QC_H
#define IMPACTD_QC_H

#include <stdbool.h>
#include <stddef.h>

#define QC_LPC_ORDER 32		/* the predictor's order at most */
#define QC_LPC_SPAN 0.000625	/* [s] the predictor's span: its order is this times fs */
#define QC_OVERLOAD_FRACTION 0.99	/* of full scale */
#define QC_FLAT_RUN 3		/* equal samples at the extreme that mean clipping */
#define QC_FORCE_RATIO 0.10	/* second force pulse / first, above which: double hit */
#define QC_FORCE_EDGE 0.05	/* a force pulse ends where |f| falls below this of its peak */
#define QC_MAX_RESPONSES 16	/* response channels qc_second_impact takes */
#define QC_MIN_DELAY 0.001	/* [s] a second impact is searched from this delay ... */
#define QC_ONSET_SLACK 3	/* frames the first spike's onset may be found early by */
#define QC_LAG_SLACK 1		/* frames before QC_MIN_DELAY the spike test's lags start */
#define QC_FIRST 0.5		/* the first impact: the first spike this high of the largest */
#define QC_SPIKE_EDGE 0.1	/* the first spike ends where the joint e^2 falls below this */
#define QC_TEMPLATE_MAX 4096	/* frames of the first impact's template at most */
#define QC_TEMPLATE_NOISE 3.0	/* template samples within this many noise deviations: zeroed */
#define QC_RATIO 0.2		/* second impact / first, above which ... */
#define QC_SHAPE 0.5		/* ... with the first spike's shape (cosine) above this ... */
#define QC_MIN_Z 6.0		/* ... and this far out of the error around it: a double hit */
#define QC_LOCAL_S 0.002	/* [s] the error around a window, each side */
#define QC_FIT_FROM 0.0012	/* [s] after the trigger the predictor's fit starts */
#define QC_FIT_S 0.02		/* [s] of free decay the predictor is fitted on */
#define QC_LPC2_SPAN 0.0003125	/* [s] the second stage's span (16 taps at 51.2 kHz) ... */
#define QC_LPC2_MIN 8		/* ... where it makes this many taps or more ... */
#define QC_LPC2_ALWAYS 12	/* ... and, fewer than this, where it gains ... */
#define QC_LPC2_GAIN 2.0	/* ... a prediction gain this large (first stage's error energy / its own) ... */
#define QC_FIT2_S 0.01		/* [s] ... fitted on this much of the first stage's error */
#define QC_SUB_AMP 0.3		/* the subspace test runs unless a rebound this size ... */
#define QC_SUB_Z 24.0		/* ... would stand this far out of the spike test's noise */
#define QC_BURST 3.0		/* error this many deviations out: not free decay, refitted without */

/*
 * True when x [size: n] reaches QC_OVERLOAD_FRACTION of full_scale, or sits
 * at its extreme for QC_FLAT_RUN samples or more while that extreme is at
 * least a quarter of full scale (clipping ahead of the ADC).
 * full_scale: in the units of x; > 0. *peak: output, max |x|.
 */
bool qc_overload(const float *x, size_t n, double full_scale, float *peak);

/* What qc_second_impact or qc_second_force found. */
struct qc_second {
	double ratio;		/* the second impact's amplitude / the first's (best lag); when no
				 * window could reach QC_RATIO, the largest bound (Cauchy-Schwarz) */
	double delay_s;		/* its delay after the first [s]; NaN when no lag was a candidate */
	double shape;		/* cosine of the template and the window at that lag, [-1, 1] */
	double z;		/* the joint correlation over its noise-only deviation */
	double contact_s;	/* the first contact's duration as measured [s] */
	double score;		/* the decision's statistic: a double hit when above 1 */
	bool found;		/* a double hit */
};

/*
 * A second pulse on a hammer record f [size: n], trigger at frame trig,
 * sample rate fs [Hz]. The first pulse is the largest |f| within 10 ms of
 * the trigger; its contact is where |f| stays above QC_FORCE_EDGE of that
 * peak. The largest |f| from one contact duration after its end on, over
 * the first peak, is the ratio (delay_s: peak to peak); a double hit above
 * QC_FORCE_RATIO (score = ratio / QC_FORCE_RATIO). A long soft pulse with a
 * shoulder stays above the edge: one contact. Returns 0, or -EINVAL.
 */
int qc_second_force(const float *f, size_t n, size_t trig, double fs, struct qc_second *out);

/* Size of qc_second_impact's work array, in doubles, for nch records of n at fs [Hz]. */
size_t qc_second_work_size(size_t n, size_t nch, double fs);

/*
 * A second impact from nch response records x[c] [size: n each], trigger at
 * frame trig, sample rate fs [Hz], without a force channel. work: scratch
 * [size: qc_second_work_size(n, nch, fs)]. Returns 0 (out filled) or -EINVAL
 * (nch 0 or above QC_MAX_RESPONSES, a record too short).
 */
int qc_second_impact(const float *const *x, size_t nch, size_t n, size_t trig, double fs,
		     double *work, struct qc_second *out);

/* The predictor's order at sample rate fs [Hz]: QC_LPC_SPAN fs, within 8..QC_LPC_ORDER. */
size_t qc_order(double fs);

#endif
