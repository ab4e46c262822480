/*
 * synth.h - impact signals from known modal parameters, for the fixture
 * generator (genfix) and the detection map (qcmap).
 *
 * A mode m is a single-degree-of-freedom system x'' + 2 zeta w x' + w^2 x =
 * R f(t) (R: residue [1/kg]), discretised exactly for a force held over
 * each sample (zero-order hold); a channel's acceleration is the sum of its
 * modes' x''. A hammer contact is a half-sine force pulse. Noise comes from
 * a seeded xorshift64* generator through Box-Muller: the same seed gives
 * the same signal, bit for bit. Pure functions; one thread per synth_rng.
 */
#ifndef IMPACTD_SYNTH_H
#define IMPACTD_SYNTH_H

#include <stddef.h>
#include <stdint.h>

struct synth_rng {
	uint64_t s;
};

/* Seed a generator (any seed, 0 included). */
void synth_seed(struct synth_rng *r, uint64_t seed);
/* Uniform in [0, 1). */
double synth_uniform(struct synth_rng *r);
/* Standard normal. */
double synth_gauss(struct synth_rng *r);

/*
 * Add a half-sine pulse of amp [N] lasting width [s] from t0 [s] to f [n]
 * sampled at rate [Hz]: f[k] += amp sin(pi (k/rate - t0) / width) where
 * 0 <= k/rate - t0 <= width.
 */
void synth_pulse(double *f, size_t n, double rate, double t0, double width, double amp);
/* Add to acc [n] the acceleration of a mode (fn [Hz], zeta, residue R) driven by f [n]. */
void synth_mode(double *acc, const double *f, size_t n, double rate, double fn, double zeta,
		double R);

/*
 * What a delta-sigma ADC does after sampling at factor x the rate: a
 * linear-phase low-pass at 0.45 of the output rate (a Blackman-windowed
 * sinc of SYNTH_FIR_TAPS taps), then every factor-th sample. in [n * factor],
 * out [n]. The filter's delay (SYNTH_FIR_TAPS / 2 input samples) is taken
 * out, so out[k] is the filtered signal at in[k * factor].
 */
#define SYNTH_FIR_TAPS 255
void synth_decimate(const double *in, size_t n, int factor, double *out);

#endif
