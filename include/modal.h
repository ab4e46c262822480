/*
 * modal.h - modal parameters by curve fitting: the poles (natural
 * frequency, damping) that every channel shares, from complex spectra.
 *
 * The estimator is the least-squares complex frequency-domain method
 * (LSCF, the common-denominator form PolyMAX and pyEMA start from). Each
 * channel's spectrum H_o is modelled as N_o(w) / D(w), polynomials of
 * order n in w = exp(-j omega dt), dt the records' sampling interval. That
 * model is exact for the spectrum of a sampled sum of damped exponentials,
 * which is what a record's free decay is. The linearised least-squares
 * problem min sum_o sum_f |N_o - H_o D|^2 has each numerator eliminated
 * (the reduced normal equations of Verboven and Guillaume), leaving one
 * real (n+1) x (n+1) system for D's coefficients, with the highest one
 * fixed to 1. The poles are the roots of D: w_r, lambda_r = -ln(w_r) / dt.
 * The fit is run over a range of orders. A pole is stable when the order
 * below has one within MODAL_DF in frequency and MODAL_DZETA in damping,
 * and a mode is a pole stable over MODAL_STABLE orders running. The linear
 * algebra is LAPACK's (Cholesky or QR, least squares, the eigenvalues of
 * D's companion matrix).
 *
 * This is the estimator alone: it does not window, read the store or
 * estimate mode shapes. Pure functions; one thread per call. They allocate
 * (a fit is made once per run, never per hit).
 */
#ifndef IMPACTD_MODAL_H
#define IMPACTD_MODAL_H

#include <complex.h>
#include <stddef.h>

#define MODAL_MAX_ORDER 80	/* the highest model order fitted */
#define MODAL_DF 0.01		/* a stable pole: frequency within this fraction ... */
#define MODAL_DZETA 0.05	/* ... and damping within this fraction of the order below's */
#define MODAL_STABLE 4		/* a mode: stable over this many orders running */
#define MODAL_MAX_ZETA 0.2	/* above this damping a pole is computational, not a mode */
#define MODAL_SAME 0.001	/* poles of two orders this close in frequency: one mode */
#define MODAL_MAC 0.98		/* ... and shape: MAC with the order below's at least this */
#define MODAL_MAX_CH 16		/* channels a fit takes at most */

/* A pole against the order below's: what of it is stable. */
enum modal_status {
	MODAL_NEW,		/* no pole within MODAL_DF in frequency */
	MODAL_FREQ,		/* stable in frequency only */
	MODAL_DAMP,		/* in frequency and damping */
	MODAL_ALL,		/* in frequency, damping and shape (MAC) */
};

/* A pole of the fitted model. */
struct modal_pole {
	double freq_hz;		/* undamped natural frequency |lambda| / 2 pi [Hz] */
	double zeta;		/* damping ratio -Re(lambda) / |lambda| */
	double complex lambda;	/* the continuous-time pole [rad/s], Im > 0 */
	int stable;		/* orders running it has been stable over (1: this one only) */
	int order;		/* the model order it came from */
	int status;		/* enum modal_status, against the order below */
};

/* The stabilisation chart: every order's poles, filled up to cap. */
struct modal_chart {
	struct modal_pole *p;	/* [cap], the caller's */
	size_t n, cap;
};

/* The data a fit reads: nch complex spectra on the same nf lines. */
struct modal_data {
	const double complex *const *h;	/* [nch], each [nf]: FRFs or spectra (borrowed) */
	size_t nch, nf;
	const double *f_hz;		/* [nf] the lines' frequencies [Hz], increasing */
	double dt;			/* [s] the records' sampling interval */
};

/*
 * The poles of the model of order n (even, 2 <= n <= MODAL_MAX_ORDER):
 * those with Im(lambda) > 0, decaying, whose frequency lies within the
 * data's band, in increasing frequency, into poles [max]. Returns their
 * count, or -EINVAL (bad arguments, fewer lines than the order needs),
 * -EDOM (a singular system: no data) or -ENOMEM.
 */
int modal_lscf(const struct modal_data *d, int n, struct modal_pole *poles, size_t max);

/*
 * The modes: the fit at every even order up to max_order (at most
 * MODAL_MAX_ORDER), and of its poles those stable over MODAL_STABLE orders
 * running (frequency, damping and shape, each against the nearest pole of
 * the order below), damping at most MODAL_MAX_ZETA. A pole's shape at an
 * order is each channel's fitted numerator at the pole, the residue but
 * for a factor the channels share. Each mode is taken where its run is
 * longest, once (poles of other orders within MODAL_SAME, or a tenth of
 * the mode's half-power bandwidth: the same mode), into modes [max] in
 * increasing frequency. chart (may be NULL): every order's poles, with
 * their status. Returns the modes' count or a negative errno as modal_lscf
 * (-EINVAL also for more than MODAL_MAX_CH channels).
 */
int modal_modes(const struct modal_data *d, int max_order, struct modal_pole *modes, size_t max,
		struct modal_chart *chart);

/*
 * The modes' shapes: for each channel o, the complex residues A_or of the
 * model H_o(omega) = sum_r A_or / (j omega - lambda_r) + conj(A_or) /
 * (j omega - conj(lambda_r)) + L_o + U_o / (j omega)^2 (the residual terms
 * of the modes below and above the band), fitted by least squares with
 * the poles held (LSFD). shapes [nm * nch]: mode r's residue on channel o
 * at r * nch + o. fit [nch] (may be NULL): per channel, 1 - |H - model|^2
 * / |H|^2 over the band. Returns 0, -EINVAL, -EDOM or -ENOMEM.
 */
int modal_shapes(const struct modal_data *d, const struct modal_pole *modes, size_t nm,
		 double complex *shapes, double *fit);

/*
 * Refine the poles of modes [nm] by nonlinear least squares: min over the
 * poles of sum_o sum_f |H_o - model_o|^2, the model modal_shapes' with its
 * residues and residual terms solved for at every step (variable
 * projection, Kaufman's Jacobian, Levenberg-Marquardt). LSCF's linearised
 * problem weighs the data by the denominator, and noise biases it (a weak,
 * heavily damped mode most); the output error does not. Start from
 * modal_modes' poles. A step is taken only when it lowers the misfit and
 * keeps every pole decaying and in the band. Then modes [0, count) are the
 * refined poles in increasing frequency, those past MODAL_MAX_ZETA left
 * out, and two that converged to one mode (as modal_modes tells them)
 * merged. Returns that count, or -EINVAL, -EDOM or -ENOMEM.
 */
int modal_refine(const struct modal_data *d, struct modal_pole *modes, size_t nm);

/* p's lambda, and the frequency and damping it gives. */
void modal_pole_set(struct modal_pole *p, double complex lambda);
/* The name of a modal_status as the store keeps it: new, frequency, damping, stable; NULL else. */
const char *modal_status_name(int status);

#endif
