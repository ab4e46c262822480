/*
 * fit.h - a run's modes: the modal fit (modal.h) of what the run measured.
 *
 * With a hammer, fit reads the averaged H1 of every response channel (the
 * run's window on it), and takes the exponential window's decay out of
 * every pole, as the peak table does. Without one, it reads the accepted
 * hits' records: of each, every channel's free decay from FIT_SKIP_S after
 * the trigger to (nearly) the record's end, as one DFT of that length (no
 * window, so nothing to correct; the length FFTW transforms fastest, its
 * factors 2, 3, 5 and 7), averaged over the hits (the decays are summed as
 * they come and transformed once: the DFT is linear). A sampled free decay is a
 * sum of damped exponentials, and a sum of such records has the same
 * poles, so the average is exactly what the estimator models; phase is
 * kept, which averaged magnitudes lose. The lines are those of the
 * analysis band.
 *
 * The modes are modal_modes' (stable in frequency, damping and shape over
 * MODAL_STABLE orders up to FIT_MAX_ORDER), their shapes modal_shapes'
 * residues, each normalised to its largest component (magnitude 1, phase
 * 0), with their MPC. It does not read or write the store. Only
 * fit_add_record may run on the per-hit path (a sum of the record's
 * responses, no allocation); fit_run runs when the run is saved. A handle
 * belongs to one thread.
 */
#ifndef IMPACTD_FIT_H
#define IMPACTD_FIT_H

#include <complex.h>
#include <stddef.h>

#include "modal.h"

#define FIT_MAX_ORDER 80	/* the highest model order fitted */
#define FIT_MAX_MODES 64	/* modes kept at most */
#define FIT_CHART_MAX 1024	/* stabilisation chart poles kept at most */
#define FIT_SKIP_S 0.001	/* [s] after the trigger a record's free decay starts (the contact) */

struct spec;
struct fit;

/* What a fit read. */
enum fit_source { FIT_NONE, FIT_H1, FIT_SPECTRA };

struct fit_mode {
	double freq_hz;			/* undamped natural frequency [Hz] */
	double zeta;			/* damping ratio */
	int stable;			/* orders running it was stable over */
	double mpc;			/* modal phase collinearity of its shape, [0, 1] */
	double complex shape[MODAL_MAX_CH];	/* per fitted channel, normalised */
};

struct fit_result {
	enum fit_source source;
	size_t nch;			/* channels fitted */
	int ch[MODAL_MAX_CH];		/* their positions in the run */
	double fit[MODAL_MAX_CH];	/* per channel: 1 - |data - model|^2 / |data|^2 */
	size_t nmodes;
	struct fit_mode modes[FIT_MAX_MODES];
	size_t nchart;			/* every order's poles, for the chart */
	struct modal_pole chart[FIT_CHART_MAX];
};

/* What a run is: its channels, their kind, and its records' geometry. */
struct fit_params {
	size_t nch;			/* channels in a record */
	int force_ch;			/* the hammer's position, -1 = none */
	size_t block;			/* frames per record */
	size_t pre;			/* frames before the trigger in a record */
	double rate;			/* [Hz] */
	double fmin, fmax;		/* [Hz] the band fitted */
};

/*
 * A fit for runs of p; allocates its buffers (and, without a hammer, an FFT
 * plan). Returns 0, -EINVAL (no response channel, more than MODAL_MAX_CH,
 * a record with no free decay) or -ENOMEM.
 */
int fit_create(struct fit **out, const struct fit_params *p);
/* NULL is a no-op. */
void fit_destroy(struct fit *f);

/* Without a hammer: one accepted hit's record [nch][block] (borrowed) into the sum. */
void fit_add_record(struct fit *f, const float *rec);
/* Forget every record added: the sums as fit_create left them. */
void fit_reset(struct fit *f);

/*
 * Fit: from sp's H1 with a hammer (sp may be NULL without one), else from
 * the records added. res is filled (source FIT_NONE and no modes when there
 * was nothing to fit). Returns the modes' count, or a negative errno
 * (-EDOM: the estimator found no solution).
 */
int fit_run(struct fit *f, const struct spec *sp, struct fit_result *res);

#endif
