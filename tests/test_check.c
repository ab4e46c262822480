/*
 * test_check.c - impactctl check and diff's limits, as a CI job uses them,
 * on the wear series (the same wheel with every mode 0.6 % and 1.4 %
 * higher): against a golden file written from the fixture's own modes
 * (frequency and damping, each on the channel it shows most on), the
 * unworn run passes and the worn one fails,
 * each mode named with its shift; a damping that changed is named too;
 * the JUnit report is XML that libxml2 reads, one test case per mode; a
 * file that is no run's peaks or modes is refused (exit 2).
 */
#include "harness.h"

#include <libxml/parser.h>
#include <libxml/tree.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *dir;
static char db[600], impactctl[512], golden[600];
static struct h_fix fx;

static int ctl(char **out, char **err, char *const args[])
{
	return h_impactctl_db(db, dir, out, err, args);
}

/* The channel a mode shows most on (its largest residue): where a CI job pins it. */
static int dominant(int m)
{
	int best = 0;

	for (int c = 1; c < fx.nch; c++)
		if (fabs(fx.m[m].res[c]) > fabs(fx.m[m].res[best]))
			best = c;
	return best;
}

/*
 * The fixture's modes, each on its dominant channel, as impactctl peaks
 * --json writes them; the damping scaled by zscale.
 */
static void write_golden(const char *path, double zscale)
{
	FILE *f = fopen(path, "w");

	assert_non_null(f);
	fputs("[\n", f);
	for (int m = 0; m < fx.nm; m++)
		fprintf(f, "%s {\"channel\": \"%s\", \"kind\": \"peak\", \"frequency_hz\": %.4f,"
			" \"damping_ratio\": %.6f}", m ? ",\n" : "", fx.ch[dominant(m)], fx.m[m].f,
			fx.m[m].zeta * zscale);
	fputs("\n]\n", f);
	fclose(f);
}

static int setup(void **state)
{
	(void)state;
	dir = h_tmpdir();
	snprintf(db, sizeof(db), "%s/check.db", dir);
	snprintf(golden, sizeof(golden), "%s/golden.json", dir);
	snprintf(impactctl, sizeof(impactctl), "%s/impactctl", BUILD_DIR);
	if (h_fix_load(&fx, "wheel_wear_0") != 0 ||
	    h_replay("wheel_wear_0", "wheel_wear_0.flac", db, "W") != 0 ||	/* run 1: as new */
	    h_replay("wheel_wear_1", "wheel_wear_1.flac", db, "W") != 0 ||	/* run 2: +0.6 % */
	    h_replay("wheel_wear_2", "wheel_wear_2.flac", db, "W") != 0)	/* run 3: +1.4 % */
		return -1;
	write_golden(golden, 1);
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	h_rmdir(dir);
	return 0;
}

/* Every mode of the golden file named in err as moved by pct (within 0.05) percent. */
static void named_with_shift(const char *err, double pct)
{
	for (int m = 0; m < fx.nm; m++) {
		char want[96];
		const char *at;

		snprintf(want, sizeof(want), "%s %.2f Hz: moved to ", fx.ch[dominant(m)], fx.m[m].f);
		if ((at = strstr(err, want)) == NULL)
			fail_msg("'%s' not in: %s", want, err);
		at = strstr(at, ", ");
		if (at == NULL || fabs(strtod(at + 2, NULL) - pct) > 0.05)
			fail_msg("%s: the shift is not %+.1f %%", want, pct);
	}
}

static void test_golden_file(void **s)
{
	char *out, *err;

	(void)s;
	/* as new: every mode within 0.5 % and its damping within 5 % of the fixture's */
	assert_int_equal(ctl(&out, &err, (char *[]){ "check", "1", "--against", golden, "--max-shift",
						 "0.5", "--max-damping-change", "5", NULL }), 0);
	assert_non_null(strstr(out, "6 of 6 peaks of "));
	free(out), free(err);
	/* worn by 1.4 %: each mode named, with its shift; by 0.6 %: within the default 1 % */
	assert_int_equal(ctl(&out, &err, (char *[]){ "check", "3", "--against", golden, NULL }), 1);
	named_with_shift(err, 1.4);
	assert_non_null(strstr(out, "0 of 6 peaks of "));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "check", "2", "--against", golden, NULL }), 0);
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "check", "2", "--against", golden, "--max-shift",
						 "0.3", NULL }), 1);
	named_with_shift(err, 0.6);
	free(out), free(err);
	/* a damping that doubled in the reference is named as a damping change */
	{
		char g2[700];

		snprintf(g2, sizeof(g2), "%s/golden2.json", dir);
		write_golden(g2, 2);
		assert_int_equal(ctl(&out, &err, (char *[]){ "check", "1", "--against", g2,
							 "--max-damping-change", "20", NULL }), 1);
		assert_non_null(strstr(err, "Hz: damping 0.0"));
		assert_non_null(strstr(err, "-50."));
		free(out), free(err);
	}
}

static void test_junit(void **s)
{
	char path[700], *out, *err;
	xmlDocPtr doc;
	xmlNodePtr suite;
	int cases = 0, failures = 0;

	(void)s;
	snprintf(path, sizeof(path), "%s/check.xml", dir);
	assert_int_equal(ctl(&out, &err, (char *[]){ "check", "3", "--against", golden, "--junit", path,
						 NULL }), 1);
	free(out), free(err);
	assert_non_null(doc = xmlReadFile(path, NULL, XML_PARSE_NONET));
	suite = xmlDocGetRootElement(doc)->children;
	while (suite && suite->type != XML_ELEMENT_NODE)
		suite = suite->next;
	assert_non_null(suite);
	assert_string_equal((const char *)suite->name, "testsuite");
	for (xmlNodePtr t = suite->children; t; t = t->next) {
		if (t->type != XML_ELEMENT_NODE)
			continue;
		cases++;
		for (xmlNodePtr f = t->children; f; f = f->next)
			if (f->type == XML_ELEMENT_NODE && strcmp((const char *)f->name, "failure") == 0) {
				xmlChar *msg = xmlGetProp(f, (const xmlChar *)"message");

				assert_non_null(strstr((const char *)msg, "moved to"));
				xmlFree(msg);
				failures++;
			}
	}
	{
		xmlChar *n = xmlGetProp(suite, (const xmlChar *)"failures");

		assert_string_equal((const char *)n, "6");
		xmlFree(n);
	}
	assert_int_equal(cases, 6);
	assert_int_equal(failures, 6);
	xmlFreeDoc(doc);
}

static void test_diff_limits(void **s)
{
	char *out, *err;

	(void)s;
	assert_int_equal(ctl(&out, &err, (char *[]){ "diff", "1", "3", NULL }), 0);	/* no limit */
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "diff", "1", "3", "--max-shift", "1", NULL }), 1);
	assert_non_null(strstr(err, "radial 1261.97 Hz: moved to") || strstr(err, "radial 1262."));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "diff", "1", "3", "--max-shift", "2", NULL }), 0);
	free(out), free(err);
}

static void test_bad_golden(void **s)
{
	char path[700], *out, *err;
	FILE *f;

	(void)s;
	snprintf(path, sizeof(path), "%s/bad.json", dir);
	assert_non_null(f = fopen(path, "w"));
	fputs("[{\"channel\": \"radial\", \"frequency_hz\": \"fast\"}]", f);
	fclose(f);
	assert_int_equal(ctl(&out, &err, (char *[]){ "check", "1", "--against", path, NULL }), 2);
	assert_non_null(strstr(err, "bad.json: item 0 has no frequency_hz number"));
	free(out), free(err);
	assert_non_null(f = fopen(path, "w"));
	fputs("not json", f);
	fclose(f);
	assert_int_equal(ctl(&out, &err, (char *[]){ "check", "1", "--against", path, NULL }), 2);
	assert_non_null(strstr(err, "bad.json: not JSON"));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "check", "1", NULL }), 2);
	assert_non_null(strstr(err, "--against FILE.json is needed"));
	free(out), free(err);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_golden_file),
		cmocka_unit_test(test_junit),
		cmocka_unit_test(test_diff_limits),
		cmocka_unit_test(test_bad_golden),
	};

	return cmocka_run_group_tests_name("check", tests, setup, teardown);
}
