/*
 * wheel.h - the ring model of a railway wheel tread (radial and axial).
 *
 * The model of the reference paper, "On the structural vibration of the
 * railway wheel" (reference/wheel-vibration-paper.md), with the completions
 * of its model notes (reference/model-notes.md): natural frequencies of the tread as a ring
 * on an elastic web (eq. 13), the first mode coupled with the hub (eqs.
 * 14-16), the radial receptance of the tread alone and with the hub (eq. 17,
 * with its mass line's sign corrected), the axial natural frequencies (the
 * roots of Delta_n, eqs. 28-29) and the axial receptance (eq. 30) with a
 * complex modulus for damping. Pure functions: no I/O, no allocation.
 *
 * Invariant: every quantity follows from struct wheel_params alone; the
 * tread's mass per length m_c and second moments I_r, I_a derive from its
 * b x h rectangle, so a thinner tread (wear) changes all of them together.
 * Frequencies are in Hz, angles in radians, receptances in m/N.
 */
#ifndef IMPACTD_WHEEL_H
#define IMPACTD_WHEEL_H

#include <complex.h>

struct wheel_params {
	double radius;			/* mean tread radius r [m] */
	double tread_width;		/* axial width b of the tread section [m] */
	double tread_thickness;		/* radial thickness h of the tread section [m] */
	double web_thickness;		/* average disc thickness d [m] */
	double youngs_modulus;		/* E [Pa] */
	double poisson_ratio;		/* nu, 0 < nu < 0.5 */
	double density;			/* rho [kg/m^3] */
	double hub_mass;		/* M_b, hub + 1/3 axle [kg] */
	double loss_factor;		/* structural damping eta of every mode */
	int modes;			/* highest mode number n computed, >= 2 */
};

/* Section and material constants derived from the parameters. */
struct wheel_derived {
	double m_c;		/* tread mass per length rho b h [kg/m] */
	double S;		/* section area b h [m^2] */
	double I_r;		/* b h^3 / 12, radial bending [m^4] */
	double I_a;		/* h b^3 / 12, axial bending [m^4] */
	double I_p;		/* I_r + I_a, polar [m^4] */
	double J;		/* rho I_p, mass moment of inertia per length [kg m] */
	double G;		/* E / (2 (1 + nu)) [Pa] */
	double C_t;		/* G S^4 / (40 I_p), torsional rigidity [N m^2] */
	double M_c;		/* 2 pi r m_c, tread mass [kg] */
};

enum wheel_branch { WHEEL_BENDING, WHEEL_TORSION };

/* The model-notes.md defaults (E = 2.1e11 Pa, r = 0.42 m, ...). */
void wheel_defaults(struct wheel_params *p);

/* Derived constants of p. d: output. */
void wheel_derive(const struct wheel_params *p, struct wheel_derived *d);

/* Web stiffness k_r = k_t = n d E / (2 r) of mode n [N/m^2] (eq. 3). */
double wheel_web_stiffness(const struct wheel_params *p, int n);

/* Radial natural frequency of ring mode n >= 1 (eq. 13) [Hz]. */
double wheel_radial_frequency(const struct wheel_params *p, int n);

/* Modal mass of radial mode n for a point load: pi r m_c (1 + 1/n^2) [kg]. */
double wheel_radial_modal_mass(const struct wheel_params *p, int n);

/* First radial mode of the tread coupled with the hub (eqs. 14-16) [Hz]. */
double wheel_hub_frequency(const struct wheel_params *p);

/*
 * Radial receptance at angle theta from the load and frequency f [Hz]:
 * tread alone (sum over n = 1..modes), or with_hub (eq. 17 corrected: mass
 * line, hub-coupled first mode, n >= 2 ring modes). f > 0.
 */
double complex wheel_radial_receptance(const struct wheel_params *p, double theta, double f,
				       int with_hub);

/*
 * Axial natural frequencies of mode n >= 1: the two roots of Delta_n = 0
 * (undamped). bending: the lower root (0 for n = 1, the rigid rocking),
 * torsion: the upper. Both in Hz. Returns 0, or -EDOM if no real root.
 */
int wheel_axial_frequencies(const struct wheel_params *p, int n, double *bending, double *torsion);

/*
 * Delta_n(omega) of eq. (30), with the complex modulus E(1 + j eta),
 * G(1 + j eta) when damped is set. omega [rad/s].
 */
double complex wheel_axial_delta(const struct wheel_params *p, int n, double omega, int damped);

/*
 * Axial receptance (eq. 30) at angle theta and frequency f [Hz] > 0, with
 * the n = 0 mass line and n = 1..modes, damped by the complex modulus.
 */
double complex wheel_axial_receptance(const struct wheel_params *p, double theta, double f);

/* One predicted natural frequency. */
struct wheel_mode {
	int axial;		/* 1 axial, 0 radial */
	int n;			/* mode number */
	int hub;		/* radial n = 1 coupled with the hub (eqs. 14-16) */
	int torsion;		/* axial: the torsion branch (else bending) */
	double frequency;	/* [Hz] */
};

/*
 * Every natural frequency the model predicts up to p->modes: radial ring
 * modes n = 1..modes, the hub-coupled first mode, axial bending n = 2..modes
 * (n = 1 is the rigid rocking at 0 Hz) and axial torsion n = 1..modes.
 * out: caller-owned [size: max]; returns the count written (<= max).
 */
int wheel_predict(const struct wheel_params *p, struct wheel_mode *out, int max);

/*
 * Set the parameter named key (the [wheel] key names: radius, tread_width,
 * tread_thickness, web_thickness, youngs_modulus, poisson_ratio, density,
 * hub_mass, loss_factor) to value. Returns 0, or -ENOENT for another name.
 */
int wheel_set(struct wheel_params *p, const char *key, double value);

#endif
