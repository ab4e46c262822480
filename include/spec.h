/*
 * spec.h - spectra and FRFs averaged over accepted impact records.
 *
 * For each record and channel: X(f_k) = dt * sum_n w[n] x[n] e^{-j2pi kn/N}
 * with N = nfft and f_k = k fs / N, so X is in (unit)/Hz. It accumulates
 * |X|^2 per channel and, with a force channel F, X F* per response, and gives
 * the averaged amplitude spectrum sqrt(mean |X|^2), H1, H2, the coherence and
 * a noise floor estimate. Responses get the exponential window (or none);
 * the force gets the force window times the same exponential (ISO 7626-5).
 * It does not judge records, find peaks or store anything.
 *
 * Invariant: the FFTW plan, buffers and windows are made in spec_create;
 * spec_add never allocates, and the same records in the same order give
 * bit-identical results.
 */
#ifndef IMPACTD_SPEC_H
#define IMPACTD_SPEC_H

#include <complex.h>
#include <stddef.h>

struct spec;

enum spec_window { SPEC_WIN_RECT, SPEC_WIN_EXP };

struct spec_params {
	size_t nfft;			/* record length [frames]; even, >= 64 */
	double rate;			/* sample rate [Hz] */
	size_t nch;			/* channels per record */
	int force_ch;			/* index of the force channel, or -1 */
	size_t pre;			/* pretrigger frames: windows are 1 up to here */
	enum spec_window window;	/* on every channel */
	double exp_end;			/* SPEC_WIN_EXP: window value at the last frame, (0, 1] */
	double force_window;		/* [s] after the trigger: unity part of the force window */
};

/* Returns 0, -EINVAL for bad params, -ENOMEM (FFTW plan or buffers). */
int spec_create(struct spec **out, const struct spec_params *p);
/* NULL is a no-op. */
void spec_destroy(struct spec *s);
/* Forget all records; keep plans and windows. */
void spec_reset(struct spec *s);

/*
 * Accumulate one record: rec deinterleaved [size: nch * nfft], channel c at
 * rec + c * nfft, physical units. No allocation.
 */
void spec_add(struct spec *s, const float *rec);

/*
 * Remember the sums as they are now (a copy made into buffers allocated at
 * create), so spec_undo can take back what was added after.
 */
void spec_mark(struct spec *s);
/*
 * Restore the sums of the last spec_mark, exactly (no subtraction), and
 * forget the mark. Returns 0, or -ENOENT without a mark.
 */
int spec_undo(struct spec *s);

/* Number of records accumulated. */
size_t spec_get_count(const struct spec *s);
/* Bins per spectrum: nfft/2 + 1. */
size_t spec_get_bins(const struct spec *s);
/* Bin spacing fs/nfft [Hz]. */
double spec_get_df(const struct spec *s);
/* Decay rate of the exponential window actually applied [1/s] (0 for rect). */
double spec_get_decay_rate(const struct spec *s);

/*
 * Outputs: caller-owned arrays of spec_get_bins(s) values. Return 0, or
 * -ENODATA when no record was added, -EINVAL for a bad channel (the force
 * channel itself has no FRF), -ENOTSUP for an FRF without a force channel.
 */
/* A(f) = sqrt(mean |X|^2) [unit/Hz]. */
int spec_get_amplitude(const struct spec *s, size_t ch, double *a);
/* H1 = sum X F* / sum |F|^2 [unit/N]. */
int spec_get_h1(const struct spec *s, size_t ch, double complex *h);
/* H2 = sum |X|^2 / sum F X* [unit/N]. */
int spec_get_h2(const struct spec *s, size_t ch, double complex *h);
/* gamma^2 = |sum X F*|^2 / (sum |F|^2 sum |X|^2), 0..1. */
int spec_get_coherence(const struct spec *s, size_t ch, double *g2);
/*
 * Noise floor: the level a white noise of the variance seen outside the
 * impacts (pretrigger, record tail) would have in A [unit/Hz], or, with
 * frf set, in |H1| [unit/N] (divided by sqrt(mean |F|^2)).
 */
int spec_get_noise_floor(const struct spec *s, size_t ch, int frf, double *floor);

#endif
