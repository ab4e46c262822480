/*
 * test_qcmap.c - the detection map's small grid (build/tools/qcmap --small),
 * as the suite runs it: the report is written whole to its file, and what
 * the README states of it holds on this grid. A hard tip's rebound (0.1 ms
 * contacts) at 0.8 of the force, from 1 ms on, at 1 % noise, is caught in
 * every cell, and no clean hit of a hard tip is flagged.
 */
#include "harness.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The numbers of a table row "| a | b | c | ... |" into v [max]; their count. */
static int row(const char *line, double *v, int max)
{
	int n = 0;
	const char *p = line;

	while (n < max && (p = strchr(p, '|')) != NULL && p[1] != '\0') {
		char *end;

		p++;
		v[n] = strtod(p, &end);
		if (end == p)
			return n;
		n++;
	}
	return n;
}

static void test_small_grid(void **state)
{
	char exe[512], md[600], out[600], err[600];
	char *argv[] = { exe, "--small", "-o", md, NULL };
	const char *dir = h_tmpdir();
	char *text, *file, *line, *save = NULL;
	int tables = 0, hard_cells = 0, hard_fp_rows = 0, gaps = 0;
	double gap[16];

	(void)state;
	snprintf(exe, sizeof(exe), "%s/tools/qcmap", BUILD_DIR);
	snprintf(md, sizeof(md), "%s/map.md", dir);
	snprintf(out, sizeof(out), "%s/map.out", dir);
	snprintf(err, sizeof(err), "%s/map.err", dir);
	assert_int_equal(h_run(argv, out, err), 0);
	text = h_slurp(out);
	file = h_slurp(md);
	assert_string_equal(text, file);	/* the file is the report */
	free(file);
	assert_non_null(strstr(text, "## Summary"));
	for (line = strtok_r(text, "\n", &save); line; line = strtok_r(NULL, "\n", &save)) {
		double v[24];
		int n;

		if (strncmp(line, "| contact ms | noise % | amp |", 30) == 0) {
			const char *p = line + 30;

			tables++;
			for (gaps = 0; gaps < 16 && (p = strchr(p, ' ')) && (gap[gaps] = atof(p)) > 0; gaps++)
				p = strchr(p + 1, '|');
			continue;
		}
		n = row(line, v, 24);
		if (n == 3 + gaps && gaps > 0 && v[0] == 0.1 && v[2] >= 0.8) {	/* a hard tip's rebounds */
			for (int i = 0; i < gaps; i++)
				if (gap[i] >= 1 && v[3 + i] < 95)
					fail_msg("hard tip, amp %g, noise %g %%, gap %g ms: %g %% detected", v[2],
						 v[1], gap[i], v[3 + i]);
			hard_cells += gaps;
		}
		if (n == 5 && v[2] == 0.1) {	/* rate, channels, contact, noise, flagged */
			if (v[4] != 0)
				fail_msg("clean hard-tip hits flagged at %g kHz, %g ch, noise %g %%: %g", v[0],
					 v[1], v[3], v[4]);
			hard_fp_rows++;
		}
	}
	assert_int_equal(tables, 4);		/* 2 rates x 1 and 2 channels */
	assert_int_equal(gaps, 4);
	assert_int_equal(hard_cells, 4 * 4);	/* every table has its hard-tip row at 0.8 */
	assert_int_equal(hard_fp_rows, 4);
	free(text);
	h_rmdir(dir);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_small_grid),
	};

	return cmocka_run_group_tests_name("qcmap", tests, NULL, NULL);
}
