/*
 * qc.h - quality checks that decide whether one impact record is usable.
 *
 * Pure functions over one channel of one record: overload (clipping), a
 * second pulse on the hammer channel, and a second impact found from a
 * response alone through the prediction error of a linear predictor (LPC):
 * the predictor whitens the ringing of the structure, so each impact stands
 * out of its residual as a spike. They do not decide the verdict (run.c
 * combines them) and never allocate.
 *
 * Invariant: the checks read the raw, unwindowed record, so a force window
 * can never hide a second hit.
 */
#ifndef IMPACTD_QC_H
#define IMPACTD_QC_H

#include <stdbool.h>
#include <stddef.h>

#define QC_LPC_ORDER 24		/* predictor order of qc_double_lpc */
#define QC_OVERLOAD_FRACTION 0.99	/* of full scale */
#define QC_FLAT_RUN 3		/* equal samples at the extreme that mean clipping */
#define QC_FORCE_RATIO 0.10	/* second force pulse / first, above which: double hit */
#define QC_LPC_RATIO 0.25	/* second residual spike / first, above which: double hit */
#define QC_LPC_MIN_Z 8.0	/* ... and jumps this many RMS out of the error before it */

/*
 * True when x [size: n] reaches QC_OVERLOAD_FRACTION of full_scale, or sits
 * at its extreme for QC_FLAT_RUN samples or more while that extreme is at
 * least a quarter of full scale (clipping ahead of the ADC).
 * full_scale: in the units of x; > 0. *peak: output, max |x|.
 */
bool qc_overload(const float *x, size_t n, double full_scale, float *peak);

/*
 * Second pulse on a hammer record f [size: n] with the trigger at frame
 * trig, sample rate fs [Hz]. The first pulse is the largest |f| within 10 ms
 * of the trigger; it ends where |f| first falls below 5 % of its peak. The
 * ratio of the largest |f| after the end (plus 0.5 ms) to the first peak is
 * returned; above QC_FORCE_RATIO it is a double hit. Returns 0 when there is
 * nothing after the first pulse.
 */
double qc_double_force(const float *f, size_t n, size_t trig, double fs);

/* Size of the work array of qc_double_lpc, in doubles, for records of n. */
size_t qc_lpc_work_size(size_t n);

/*
 * Second impact on a response record x [size: n], trigger at frame trig,
 * sample rate fs [Hz]. Fits an order-QC_LPC_ORDER predictor to up to 200 ms
 * of free decay from 2 ms after the trigger (autocorrelation method, so the
 * first impact does not bias it). The first impact is the most energetic
 * 0.5 ms of prediction error within 1 ms of the trigger; the error from
 * 2 ms after it on is correlated with that spike (a matched filter: a
 * second impact has the same shape), giving about the amplitude ratio of a
 * second impact to the first. A candidate must exceed QC_LPC_RATIO; its
 * *z is the correlation over its RMS in the 10 ms before (a jump, not the
 * slow decay of a long pulse or an error the predictor left unwhitened).
 * Returns the ratio of the most significant candidate, or, with none, the
 * largest ratio seen (where no window's energy could reach QC_LPC_RATIO,
 * its Cauchy-Schwarz bound: the correlation is then not computed) and
 * *z = 0. A double hit is ratio > QC_LPC_RATIO
 * and *z > QC_LPC_MIN_Z. Second impacts less than about 3.5 ms after the
 * first are not resolved. work: scratch [size: qc_lpc_work_size(n)].
 */
double qc_double_lpc(const float *x, size_t n, size_t trig, double fs, double *work, double *z);

/*
 * Levinson-Durbin: predictor a [size: order+1] (a[0] = 1) from the
 * autocorrelation r [size: order+1], so that e[k] = sum_j a[j] x[k-j] is
 * the prediction error. Returns 0, or -EDOM when r[0] <= 0 (silence).
 */
int qc_levinson(const double *r, double *a, size_t order);

#endif
