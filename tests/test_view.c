/*
 * test_view.c - what a hit's view shows of the running average, in a live
 * session over a recording with a soft hammer tip (1 ms half-sine
 * contacts) and known modes: the force spectrum's usable band where the
 * closed form of a half-sine's spectrum has fallen 10 dB; H1 peaks at the
 * fixture's modes, coherent there and incoherent at the force's first
 * zero (1.5 kHz); no FRF and no peak on the force channel; the model's
 * frequencies as impactctl model prints them; and the page, rendered by
 * headless Chromium, drawing the H1, the coherence and the force spectrum
 * with its band.
 */
#include "harness.h"

#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static struct h_daemon dm;
static char sock[600], conf[600], db[600], url[256], token[80];
static int pid, port;

static int ctl(char **out, char **err, char *const args[])
{
	return h_impactctl(sock, h_dir, out, err, args);
}

static int setup(void **state)
{
	int rc;

	h_dir_setup(state);
	rc = h_page_daemon(&dm, "soft_hammer_25k6", "soft_hammer_25k6.wav");
	memcpy(sock, dm.sock, sizeof(sock)), memcpy(conf, dm.conf, sizeof(conf));
	memcpy(db, dm.db, sizeof(db)), memcpy(url, dm.url, sizeof(url));
	memcpy(token, dm.token, sizeof(token));
	port = dm.port, pid = dm.pid;
	return rc;
}

static int teardown(void **state)
{
	h_kill(pid);
	return h_dir_teardown(state);
}

/* The member "key": number after from, or NAN (null, absent). */
static double num(const char *from, const char *key)
{
	const char *q = strstr(from, key);

	return q && strncmp(q + strlen(key), "null", 4) ? strtod(q + strlen(key), NULL) : NAN;
}

/* Bucket b of channel at's array "key", or NAN (null). */
static double bucket(const char *at, const char *key, int b)
{
	const char *q = strstr(at, key);
	char *end;

	assert_non_null(q);
	q += strlen(key);
	for (int i = 0; i < b; i++)
		q = strchr(q, ',') + 1;
	return strncmp(q, "null", 4) ? strtod(q, &end) : NAN;
}

/* A peak of kind within tol [relative] of f among channel at's peaks (up to its end). */
static bool has_peak(const char *at, double f, double tol)
{
	const char *p = strstr(at, "\"peaks\":["), *end = p ? strstr(p, "]}") : NULL;

	for (const char *q = p; q && q < end && (q = strstr(q, "\"frequency_hz\":")) && q < end; q++)
		if (fabs(strtod(q + 15, NULL) - f) <= tol * f && strncmp(q - 7, "\"peak\",", 7) == 0)
			return true;
	return false;
}

/* The closed form: |cos(pi f T) / (1 - 4 f^2 T^2)| of a half-sine of T [s] falls to -10 dB at. */
static double half_sine_band(double T)
{
	double lo = 0.01, hi = 1.49;

	for (int i = 0; i < 60; i++) {
		double x = (lo + hi) / 2, g = fabs(cos(M_PI * x) / (1 - 4 * x * x));

		*(g > pow(10, -0.5) ? &lo : &hi) = x;
	}
	return lo / T;
}

static void test_view_of_the_average(void **s)
{
	char *out, *err, *model, *ch[3];
	struct h_fix fx;
	int w, fmax_b, n = 256;
	double fmax, band;

	(void)s;
	h_fix_load(&fx, "soft_hammer_25k6");
	w = h_ctl_connect(sock, "{\"v\":1,\"cmd\":\"watch\"}\n");
	h_wait_line(w, "\"watching\":true", 5000);
	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", "W-VIEW", NULL }), 0);
	free(out), free(err);
	h_wait_line(w, "\"event\":\"hit\",\"index\":4,", 30000);
	assert_int_equal(ctl(&out, &err, (char *[]){ "hit", "4", NULL }), 0);
	free(err);
	assert_non_null(ch[0] = strstr(out, "{\"name\":\"force\""));
	assert_non_null(ch[1] = strstr(out, "{\"name\":\"radial\""));
	assert_non_null(ch[2] = strstr(out, "{\"name\":\"axial\""));

	/* the usable band: the half-sine's closed form for the fixture's contact */
	band = num(out, "\"usable_band_hz\":");
	assert_true(fx.h[0].width == 0.001);
	if (!(fabs(band - half_sine_band(fx.h[0].width)) < 0.01 * half_sine_band(fx.h[0].width)))
		fail_msg("usable band %.2f Hz, the closed form %.2f Hz", band, half_sine_band(0.001));
	/* the force: no FRF, no peak */
	assert_true(isnan(bucket(ch[0], "\"h1\":[", 10)));
	assert_non_null(strstr(ch[0], "\"peaks\":[]"));
	fmax = num(out, "\"fmax\":");
	fmax_b = (int)(1500 / fmax * n);	/* the force's first zero: 1.5 / T */
	for (int c = 1; c <= 2; c++) {
		/* each mode in the band: an H1 peak, coherent; the close pair (1 %, within the
		 * exponential window's half-power bandwidth) as one peak at least: the fit's work */
		for (int m = 0; m < fx.nm; m++) {
			double f = fx.m[m].f;

			if (f > band || strncmp(fx.m[m].id, "pair", 4) == 0)
				continue;
			if (!has_peak(ch[c], f, 0.002))
				fail_msg("channel %d: no peak within 0.2 %% of %s at %.1f Hz", c, fx.m[m].id, f);
			if (!(bucket(ch[c], "\"coherence\":[", (int)(f / fmax * n)) > 0.99))
				fail_msg("channel %d: coherence %.4f at %.1f Hz", c,
					 bucket(ch[c], "\"coherence\":[", (int)(f / fmax * n)), f);
		}
		assert_true(has_peak(ch[c], 623.1, 0.006));
		assert_true(bucket(ch[c], "\"coherence\":[", fmax_b) < 0.5);
	}
	/* the model's frequencies, as impactctl model prints them for this configuration */
	{
		char exe[512], o[700];
		char *argv[] = { exe, "model", "--config", conf, "--json", NULL };
		const char *q = strstr(out, "\"predictions\":[");
		int k = 0;

		snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
		snprintf(o, sizeof(o), "%s/model.json", h_dir);
		assert_int_equal(h_run(argv, o, NULL), 0);
		assert_non_null(model = h_slurp(o));
		assert_non_null(q);
		for (const char *m = model; (m = strstr(m, "\"frequency_hz\":")) != NULL; m++, k++) {
			char want[64];

			snprintf(want, sizeof(want), "\"frequency_hz\":%.2f}", strtod(m + 15, NULL));
			if (!strstr(q, want))
				fail_msg("prediction %s not in the view's %.300s", want, q);
		}
		assert_true(k > 0);
		free(model);
	}
	/* the page draws it: H1 with its peaks, the coherence, the force with its band */
	{
		char page[400], want[96], *dom;

		snprintf(page, sizeof(page), "%s?token=%s&snapshot", url, token);
		dom = h_browser_dom(page);
		assert_non_null(strstr(dom, "H1 of the running average, its peaks, the model's frequencies"));
		assert_non_null(strstr(dom, ">coherence<"));
		snprintf(want, sizeof(want), "force spectrum: usable band to %.0f Hz (10 dB down)", band);
		if (!strstr(dom, want))
			fail_msg("the page does not say '%s'", want);
		assert_non_null(strstr(dom, "peaks of the average: radial 3"));
		assert_true(strstr(dom, "beyond the usable band") != NULL);	/* the 2.6 kHz mode */
		assert_true(strstr(dom, "<canvas") != NULL);
		free(dom);
	}
	free(out);
	assert_int_equal(ctl(&out, &err, (char *[]){ "abort", NULL }), 0);
	free(out), free(err);
	close(w);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_view_of_the_average),
	};

	return cmocka_run_group_tests_name("view", tests, setup, teardown);
}
