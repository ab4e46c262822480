/*
 * wheel.c - the ring model of a railway wheel tread (see wheel.h).
 *
 * Equation numbers are the paper's; model-notes.md gives the modal mass,
 * Delta_n and the corrected sign of eq. (17).
 */
#include "wheel.h"

#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

void wheel_defaults(struct wheel_params *p)
{
	p->radius = 0.42;
	p->tread_width = 0.135;
	p->tread_thickness = 0.075;
	p->web_thickness = 0.020;
	p->youngs_modulus = 2.1e11;
	p->poisson_ratio = 0.3;
	p->density = 7850;
	p->hub_mass = 273;
	p->loss_factor = 0.005;
	p->modes = 6;
}

void wheel_derive(const struct wheel_params *p, struct wheel_derived *d)
{
	double b = p->tread_width, h = p->tread_thickness;

	d->S = b * h;
	d->m_c = p->density * d->S;
	d->I_r = b * h * h * h / 12.0;
	d->I_a = h * b * b * b / 12.0;
	d->I_p = d->I_r + d->I_a;
	d->J = p->density * d->I_p;
	d->G = p->youngs_modulus / (2.0 * (1.0 + p->poisson_ratio));
	d->C_t = d->G * d->S * d->S * d->S * d->S / (40.0 * d->I_p);	/* eq. (24) */
	d->M_c = 2.0 * M_PI * p->radius * d->m_c;			/* eq. (14) */
}

double wheel_web_stiffness(const struct wheel_params *p, int n)
{
	return n * p->web_thickness * p->youngs_modulus / (2.0 * p->radius);	/* eq. (3) */
}

/* omega_n^2 of eq. (13) [rad^2/s^2] */
static double radial_w2(const struct wheel_params *p, const struct wheel_derived *d, int n)
{
	double r = p->radius, k = wheel_web_stiffness(p, n), n2 = (double)n * n;
	double num = p->youngs_modulus * d->I_r * n2 * (n2 - 1) * (n2 - 1) + (k + n2 * k) * r * r * r * r;

	return num / (d->m_c * (n2 + 1)) / (r * r * r * r);
}

double wheel_radial_frequency(const struct wheel_params *p, int n)
{
	struct wheel_derived d;

	wheel_derive(p, &d);
	return sqrt(radial_w2(p, &d, n)) / (2.0 * M_PI);
}

double wheel_radial_modal_mass(const struct wheel_params *p, int n)
{
	struct wheel_derived d;

	wheel_derive(p, &d);
	return M_PI * p->radius * d.m_c * (1.0 + 1.0 / ((double)n * n));
}

/* omega_1^2 of the tread-hub pair, and mu = M_c / M_b */
static double hub_w2(const struct wheel_params *p, const struct wheel_derived *d, double *mu)
{
	double k = wheel_web_stiffness(p, 1);
	double ke = M_PI * p->radius * (k + k);			/* eq. (15) */
	double Mc = d->M_c, Mb = p->hub_mass;

	*mu = Mc / Mb;
	return ke * (Mc + Mb) / (Mc * Mb);
}

double wheel_hub_frequency(const struct wheel_params *p)
{
	struct wheel_derived d;
	double mu;

	wheel_derive(p, &d);
	return sqrt(hub_w2(p, &d, &mu)) / (2.0 * M_PI);
}

double complex wheel_radial_receptance(const struct wheel_params *p, double theta, double f,
				       int with_hub)
{
	struct wheel_derived d;
	double w = 2.0 * M_PI * f, eta = p->loss_factor;
	double complex a = 0;
	int n0 = 1;

	wheel_derive(p, &d);
	if (with_hub) {
		double mu, w1 = hub_w2(p, &d, &mu);

		/* eq. (17), the first term a mass line: -1 / (omega^2 (M_c + M_b)) */
		a += -1.0 / (w * w * (d.M_c + p->hub_mass));
		a += 1.0 / (d.M_c * (1.0 + mu) * (w1 - w * w + I * eta * w1));
		n0 = 2;
	}
	for (int n = n0; n <= p->modes; n++) {
		double wn = radial_w2(p, &d, n);
		double Mn = M_PI * p->radius * d.m_c * (1.0 + 1.0 / ((double)n * n));

		a += cos(n * theta) / (Mn * (wn - w * w + I * eta * wn));
	}
	return a;
}

/*
 * Delta_n r = A_n P_n + n^4 (EI_a + C_t)^2 / r^2, with
 * A_n = (EI_a n^4 + C_t n^2) / r^2 - m_c r^2 w^2 - rho I_a n^2 w^2 and
 * P_n = J r^2 w^2 - n^2 C_t - EI_a (model-notes.md section 3).
 */
static double complex axial_terms(const struct wheel_params *p, int n, double w, int damped,
				  double complex *Pn)
{
	struct wheel_derived d;
	double r = p->radius, n2 = (double)n * n, w2 = w * w;
	double complex loss = damped ? 1.0 + I * p->loss_factor : 1.0;
	double complex EIa, Ct, An;

	wheel_derive(p, &d);
	EIa = p->youngs_modulus * d.I_a * loss;
	Ct = d.C_t * loss;
	An = (EIa * n2 * n2 + Ct * n2) / (r * r) - d.m_c * r * r * w2 - p->density * d.I_a * n2 * w2;
	*Pn = d.J * r * r * w2 - n2 * Ct - EIa;
	return (An * *Pn + n2 * n2 * (EIa + Ct) * (EIa + Ct) / (r * r)) / r;
}

double complex wheel_axial_delta(const struct wheel_params *p, int n, double omega, int damped)
{
	double complex P;

	return axial_terms(p, n, omega, damped, &P);
}

int wheel_axial_frequencies(const struct wheel_params *p, int n, double *bending, double *torsion)
{
	struct wheel_derived d;
	double r = p->radius, n2 = (double)n * n, EIa, a0, a1, p0, A, B, C, disc, q, x1, x2;

	wheel_derive(p, &d);
	EIa = p->youngs_modulus * d.I_a;
	/* Delta_n r = (a0 - a1 x)(J r^2 x - p0) + n^4 (EI_a + C_t)^2 / r^2, x = omega^2 */
	a0 = (EIa * n2 * n2 + d.C_t * n2) / (r * r);
	a1 = d.m_c * r * r + p->density * d.I_a * n2;
	p0 = n2 * d.C_t + EIa;
	A = -a1 * d.J * r * r;
	B = a0 * d.J * r * r + a1 * p0;
	/* -a0 p0 + n^4 (EI_a + C_t)^2 / r^2, expanded: exactly 0 for n = 1 */
	C = -n2 / (r * r) * EIa * d.C_t * (n2 - 1) * (n2 - 1);
	disc = B * B - 4 * A * C;
	if (disc < 0)
		return -EDOM;
	/* the numerically stable pair of roots */
	q = -0.5 * (B + copysign(sqrt(disc), B));
	x1 = q / A;
	x2 = q != 0 ? C / q : 0;
	if (x1 > x2) {
		double t = x1;

		x1 = x2;
		x2 = t;
	}
	*bending = x1 > 0 ? sqrt(x1) / (2.0 * M_PI) : 0.0;	/* n = 1: the root at 0 */
	*torsion = x2 > 0 ? sqrt(x2) / (2.0 * M_PI) : 0.0;
	return 0;
}

double complex wheel_axial_receptance(const struct wheel_params *p, double theta, double f)
{
	struct wheel_derived d;
	double w = 2.0 * M_PI * f;
	double complex a;

	wheel_derive(p, &d);
	a = -1.0 / (d.M_c * w * w);			/* n = 0: the rigid mass line */
	for (int n = 1; n <= p->modes; n++) {
		double complex P, D = axial_terms(p, n, w, 1, &P);

		a += (1.0 / M_PI) * P / D * cos(n * theta);
	}
	return a;
}

int wheel_predict(const struct wheel_params *p, struct wheel_mode *out, int max)
{
	int k = 0;

	for (int n = 1; n <= p->modes && k < max; n++)
		out[k++] = (struct wheel_mode){ 0, n, 0, 0, wheel_radial_frequency(p, n) };
	if (k < max)
		out[k++] = (struct wheel_mode){ 0, 1, 1, 0, wheel_hub_frequency(p) };
	for (int n = 1; n <= p->modes; n++) {
		double bend, tors;

		if (wheel_axial_frequencies(p, n, &bend, &tors) < 0)
			continue;
		if (n >= 2 && k < max)
			out[k++] = (struct wheel_mode){ 1, n, 0, 0, bend };
		if (k < max)
			out[k++] = (struct wheel_mode){ 1, n, 0, 1, tors };
	}
	return k;
}

int wheel_set(struct wheel_params *p, const char *key, double value)
{
	static const struct { const char *name; size_t off; } keys[] = {
		{ "radius", offsetof(struct wheel_params, radius) },
		{ "tread_width", offsetof(struct wheel_params, tread_width) },
		{ "tread_thickness", offsetof(struct wheel_params, tread_thickness) },
		{ "web_thickness", offsetof(struct wheel_params, web_thickness) },
		{ "youngs_modulus", offsetof(struct wheel_params, youngs_modulus) },
		{ "poisson_ratio", offsetof(struct wheel_params, poisson_ratio) },
		{ "density", offsetof(struct wheel_params, density) },
		{ "hub_mass", offsetof(struct wheel_params, hub_mass) },
		{ "loss_factor", offsetof(struct wheel_params, loss_factor) },
	};

	for (size_t i = 0; i < sizeof(keys) / sizeof(keys[0]); i++)
		if (strcmp(keys[i].name, key) == 0) {
			*(double *)((char *)p + keys[i].off) = value;
			return 0;
		}
	return -ENOENT;
}
