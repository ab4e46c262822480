/*
 * test_wheel.c - the ring model against the paper's numbers, model-notes.md's
 * tables, and checks computed here another way.
 */
#include "harness.h"

#include "wheel.h"

#include <complex.h>
#include <errno.h>
#include <stdlib.h>

/* Relative closeness: |a - b| <= tol * |b|. */
#define assert_rel(a, b, tol) assert_near((a), (b), (tol) * fabs((double)(b)))

static void test_paper_numbers(void **s)
{
	static const double radial[6] = { 1262, 1805, 2317, 2922, 3691, 4662 };
	static const double axial[6] = { 392, 1150, 2180, 3394, 4695, 5982 };
	struct wheel_params p;
	double bend, tors;

	(void)s;
	wheel_defaults(&p);
	/* the paper: 1261 Hz (tread, first), 1798 Hz (second), 1678 Hz (with hub) */
	assert_rel(wheel_radial_frequency(&p, 1), 1261, 0.01);
	assert_rel(wheel_radial_frequency(&p, 2), 1798, 0.006);
	assert_rel(wheel_hub_frequency(&p), 1678, 0.01);
	/* model-notes.md tables, within 0.5 % */
	for (int n = 1; n <= 6; n++)
		assert_rel(wheel_radial_frequency(&p, n), radial[n - 1], 0.005);
	for (int n = 2; n <= 7; n++) {
		assert_int_equal(wheel_axial_frequencies(&p, n, &bend, &tors), 0);
		assert_rel(bend, axial[n - 2], 0.005);
		assert_true(tors > bend);
	}
}

/* The derived section: rho b h = 79.5 kg/m and b h^3 / 12 = 4.75e-6 m^4 (paper). */
static void test_section(void **s)
{
	struct wheel_params p;
	struct wheel_derived d;

	(void)s;
	wheel_defaults(&p);
	wheel_derive(&p, &d);
	assert_rel(d.m_c, 79.5, 0.001);
	assert_rel(d.I_r, 4.75e-6, 0.001);
	assert_rel(d.M_c, 2 * M_PI * 0.42 * 79.48125, 1e-12);
	assert_rel(wheel_radial_modal_mass(&p, 1), d.M_c, 1e-12);	/* M_1 is the whole tread */
}

static uint64_t rs = 0x9E3779B97F4A7C15ULL;

static double urand(double lo, double hi)
{
	rs ^= rs << 13;
	rs ^= rs >> 7;
	rs ^= rs << 17;
	return lo + (hi - lo) * (double)(rs >> 11) / 9007199254740992.0;
}

/*
 * Eq. (13) written out here from the paper, for randomly drawn wheels:
 * omega_n = 1/r^2 sqrt((E I_r n^2 (n^2-1)^2 + (k_t + n^2 k_r) r^4) / (m_c (n^2+1))).
 */
static void test_eq13_random_wheels(void **s)
{
	(void)s;
	for (int trial = 0; trial < 200; trial++) {
		struct wheel_params p;
		double r, b, h, d, E, mc, Ir;

		wheel_defaults(&p);
		p.radius = r = urand(0.3, 0.6);
		p.tread_width = b = urand(0.10, 0.16);
		p.tread_thickness = h = urand(0.03, 0.09);
		p.web_thickness = d = urand(0.01, 0.04);
		p.youngs_modulus = E = urand(1.9e11, 2.2e11);
		p.density = urand(7700, 7900);
		mc = p.density * b * h;
		Ir = b * h * h * h / 12;
		for (int n = 1; n <= 8; n++) {
			double k = n * d * E / (2 * r), n2 = n * n;
			double w = sqrt((E * Ir * n2 * (n2 - 1) * (n2 - 1) + (k + n2 * k) * pow(r, 4)) /
					(mc * (n2 + 1))) / (r * r);

			assert_rel(wheel_radial_frequency(&p, n), w / (2 * M_PI), 1e-12);
		}
	}
}

/*
 * Well below the first mode the tread-only receptance tends to the static
 * compliance of its modal sum, sum cos(n theta) / (M_n omega_n^2 (1 + j eta)),
 * summed here from the natural frequencies and modal masses.
 */
static void test_receptance_static_limit(void **s)
{
	struct wheel_params p;

	(void)s;
	wheel_defaults(&p);
	p.modes = 12;
	for (double th = 0; th < M_PI; th += M_PI / 5) {
		double complex stat = 0, a = wheel_radial_receptance(&p, th, 0.01, 0);

		for (int n = 1; n <= p.modes; n++) {
			double wn = 2 * M_PI * wheel_radial_frequency(&p, n);

			stat += cos(n * th) / (wheel_radial_modal_mass(&p, n) * wn * wn * (1 + I * p.loss_factor));
		}
		assert_near(creal(a), creal(stat), 1e-9 * cabs(stat));
		assert_near(cimag(a), cimag(stat), 1e-9 * cabs(stat));
	}
	/* with the hub, the rigid mass line dominates at low frequency: -1/(w^2 (M_c + M_b)) */
	{
		struct wheel_derived d;
		double f = 1.0, w = 2 * M_PI * f;
		double complex a = wheel_radial_receptance(&p, 0, f, 1);

		wheel_derive(&p, &d);
		assert_rel(creal(a), -1 / (w * w * (d.M_c + p.hub_mass)), 1e-3);
	}
}

/* The receptance peaks where eq. (13) puts the modes (light damping). */
static void test_radial_poles(void **s)
{
	struct wheel_params p;

	(void)s;
	wheel_defaults(&p);
	p.loss_factor = 1e-4;
	for (int n = 2; n <= 4; n++) {
		double fn = wheel_radial_frequency(&p, n), best = 0, fbest = 0;

		for (double f = fn * 0.99; f < fn * 1.01; f += fn * 1e-6) {
			double v = cabs(wheel_radial_receptance(&p, 0, f, 0));

			if (v > best) {
				best = v;
				fbest = f;
			}
		}
		assert_rel(fbest, fn, 2e-5);
	}
}

/*
 * Each pole of the axial receptance is a root of Delta_n: at the roots
 * Delta_n vanishes, and the lightly damped receptance peaks there. n = 1
 * has its bending root at 0 (rigid rocking).
 */
static void test_axial_poles_are_roots(void **s)
{
	struct wheel_params p;
	double b1, t1;

	(void)s;
	wheel_defaults(&p);
	p.loss_factor = 1e-4;
	assert_int_equal(wheel_axial_frequencies(&p, 1, &b1, &t1), 0);
	assert_near(b1, 0, 0);
	assert_true(t1 > 1000);
	assert_near(cabs(wheel_axial_delta(&p, 1, 0, 0)), 0, 1e-9 * cabs(wheel_axial_delta(&p, 1, 1000, 0)));
	for (int n = 2; n <= 5; n++) {
		double bend, tors, best = 0, fbest = 0, scale;

		assert_int_equal(wheel_axial_frequencies(&p, n, &bend, &tors), 0);
		scale = cabs(wheel_axial_delta(&p, n, 2 * M_PI * bend * 0.9, 0));
		assert_true(cabs(wheel_axial_delta(&p, n, 2 * M_PI * bend, 0)) < 1e-8 * scale);
		assert_true(cabs(wheel_axial_delta(&p, n, 2 * M_PI * tors, 0)) < 1e-8 * scale);
		/* the peak of the receptance near the bending root is at the root */
		for (double f = bend * 0.995; f < bend * 1.005; f += bend * 1e-6) {
			double v = cabs(wheel_axial_receptance(&p, 0, f));

			if (v > best) {
				best = v;
				fbest = f;
			}
		}
		assert_rel(fbest, bend, 2e-5);
	}
}

/*
 * Figs. 5 and 6: every radial frequency n = 1..4 falls as r grows, and as
 * the tread thickens over the wear range, from 40 mm (worn) to 80 mm (a new
 * tread is 75 mm). (Past about 85 mm the ring's bending term takes over
 * for n = 4 and its frequency turns up again: outside any real tread.)
 */
static void test_sweep_trends(void **s)
{
	(void)s;
	for (int n = 1; n <= 4; n++) {
		struct wheel_params p;
		double prev = INFINITY;

		wheel_defaults(&p);
		for (double r = 0.30; r <= 0.60 + 1e-9; r += 0.02) {
			double f;

			assert_int_equal(wheel_set(&p, "radius", r), 0);
			f = wheel_radial_frequency(&p, n);
			assert_true(f < prev);
			prev = f;
		}
		wheel_defaults(&p);
		prev = INFINITY;
		for (double h = 0.040; h <= 0.080 + 1e-9; h += 0.0025) {
			double f;

			assert_int_equal(wheel_set(&p, "tread_thickness", h), 0);
			f = wheel_radial_frequency(&p, n);
			assert_true(f < prev);	/* wear (a thinner tread) raises it */
			prev = f;
		}
	}
	{
		struct wheel_params p;

		wheel_defaults(&p);
		assert_int_equal(wheel_set(&p, "modes", 3), -ENOENT);	/* not a swept value */
		assert_int_equal(wheel_set(&p, "nonsense", 1), -ENOENT);
	}
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_paper_numbers),
		cmocka_unit_test(test_section),
		cmocka_unit_test(test_eq13_random_wheels),
		cmocka_unit_test(test_receptance_static_limit),
		cmocka_unit_test(test_radial_poles),
		cmocka_unit_test(test_axial_poles_are_roots),
		cmocka_unit_test(test_sweep_trends),
	};

	return cmocka_run_group_tests_name("wheel", tests, NULL, NULL);
}
