/*
 * test_export.c - impactctl export: UFF 58 read back by a reader written
 * here from the format's record layout (not the exporter's code), CSV and
 * JSON against the stored spectra, and the errors.
 */
#include "harness.h"

#include <complex.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <dirent.h>
#include <unistd.h>

static const char *dir;
static char db[600], impactctl[512];

static int setup(void **state)
{
	char exe[512], file[1024], conf[1024];
	char *argv[] = { exe, "--replay", file, "--config", conf, "--db", db, "--wheel", "W-3", NULL };

	(void)state;
	dir = h_tmpdir();
	snprintf(db, sizeof(db), "%s/exp.db", dir);
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(impactctl, sizeof(impactctl), "%s/impactctl", BUILD_DIR);
	snprintf(file, sizeof(file), "%s/wheel_hammer_float_51k2.wav", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_hammer_float_51k2.conf", FIXTURE_DIR);
	return h_run(argv, NULL, NULL) == 0 ? 0 : -1;
}

static int teardown(void **state)
{
	(void)state;
	h_rmdir(dir);
	return 0;
}

static int export_to(const char *fmt, const char *path)
{
	char *argv[] = { impactctl, "--db", db, "export", "1", "--format", (char *)fmt, "-o",
			 (char *)path, NULL };

	return h_run(argv, NULL, NULL);
}

/* ---- an independent UFF 58 reader ---------------------------------------- */

struct uff58 {
	char id1[81];		/* "<channel> <quantity> (impactd)": the exporter's own naming */
	int func, func_id, rsp_node, rsp_dir, ref_node, ref_dir;
	char rsp_name[11], ref_name[11];
	int ord_type, npts, spacing;
	double xmin, dx;
	int spec[4], len_exp[4], force_exp[4];	/* abscissa, numerator, denominator, z */
	char label[4][21], units[4][21];
	double *v;				/* npts values, or 2 npts for complex */
	int nv;
};

/* Field [a, a+w) of a line, as a trimmed string. */
static void field(const char *line, int a, int w, char *out)
{
	int n = (int)strlen(line), i = 0;

	for (int k = a; k < a + w && k < n && line[k] != '\n'; k++)
		out[i++] = line[k];
	out[i] = '\0';
	while (i > 0 && out[i - 1] == ' ')
		out[--i] = '\0';
	memmove(out, out + strspn(out, " "), strlen(out + strspn(out, " ")) + 1);
}

static long ifield(const char *line, int a, int w)
{
	char b[64];

	field(line, a, w, b);
	return strtol(b, NULL, 10);
}

static double dfield(const char *line, int a, int w)
{
	char b[64];

	field(line, a, w, b);
	return strtod(b, NULL);
}

/* Read every dataset 58 of the file; returns how many (<= max). */
static int uff_read(const char *path, struct uff58 *out, int max)
{
	FILE *f = fopen(path, "r");
	char line[256], prev[256] = "";
	int n = 0;

	assert_non_null(f);
	while (fgets(line, sizeof(line), f)) {
		struct uff58 *d;
		char rec[13][256];

		if (!(strncmp(prev, "    -1", 6) == 0 && strncmp(line, "    58", 6) == 0)) {
			snprintf(prev, sizeof(prev), "%s", line);
			continue;
		}
		assert_true(n < max);
		d = &out[n++];
		memset(d, 0, sizeof(*d));
		for (int r = 1; r <= 11; r++)
			assert_non_null(fgets(rec[r], sizeof(rec[r]), f));
		field(rec[1], 0, 80, d->id1);
		/* R6: I5,I10,I5,I10,1X,10A1,I10,I4,1X,10A1,I10,I4 */
		d->func = (int)ifield(rec[6], 0, 5);
		d->func_id = (int)ifield(rec[6], 5, 10);
		field(rec[6], 31, 10, d->rsp_name);
		d->rsp_node = (int)ifield(rec[6], 41, 10);
		d->rsp_dir = (int)ifield(rec[6], 51, 4);
		field(rec[6], 56, 10, d->ref_name);
		d->ref_node = (int)ifield(rec[6], 66, 10);
		d->ref_dir = (int)ifield(rec[6], 76, 4);
		/* R7: 3I10,3E13.5 */
		d->ord_type = (int)ifield(rec[7], 0, 10);
		d->npts = (int)ifield(rec[7], 10, 10);
		d->spacing = (int)ifield(rec[7], 20, 10);
		d->xmin = dfield(rec[7], 30, 13);
		d->dx = dfield(rec[7], 43, 13);
		/* R8-R11: I10,3I5,2(1X,20A1) */
		for (int a = 0; a < 4; a++) {
			const char *l = rec[8 + a];

			d->spec[a] = (int)ifield(l, 0, 10);
			d->len_exp[a] = (int)ifield(l, 10, 5);
			d->force_exp[a] = (int)ifield(l, 15, 5);
			field(l, 26, 20, d->label[a]);
			field(l, 47, 20, d->units[a]);
		}
		/* R12: 4E20.12 per line, until -1 */
		d->nv = (d->ord_type == 5 || d->ord_type == 6) ? 2 * d->npts : d->npts;
		d->v = malloc(sizeof(double) * (size_t)d->nv);
		for (int k = 0; k < d->nv;) {
			assert_non_null(fgets(line, sizeof(line), f));
			for (int i = 0; i < 4 && k < d->nv; i++)
				d->v[k++] = dfield(line, 20 * i, 20);
		}
		assert_non_null(fgets(line, sizeof(line), f));
		assert_int_equal(strncmp(line, "    -1", 6), 0);
		prev[0] = '\0';
	}
	fclose(f);
	return n;
}

/* The stored lines of (channel, quantity), in frequency order. */
static int stored(const char *ch, const char *qty, double *f, double *mag, double *ph, double *coh,
		  int max)
{
	sqlite3 *d;
	sqlite3_stmt *st;
	int n = 0;

	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	sqlite3_prepare_v2(d, "SELECT frequency_hz, magnitude, phase_deg, coherence FROM spectrum_lines"
			      " WHERE run_id = 1 AND channel = ? AND quantity = ? ORDER BY frequency_hz",
			   -1, &st, NULL);
	sqlite3_bind_text(st, 1, ch, -1, SQLITE_STATIC);
	sqlite3_bind_text(st, 2, qty, -1, SQLITE_STATIC);
	while (sqlite3_step(st) == SQLITE_ROW && n < max) {
		f[n] = sqlite3_column_double(st, 0);
		mag[n] = sqlite3_column_double(st, 1);
		ph[n] = sqlite3_column_type(st, 2) == SQLITE_NULL ? NAN : sqlite3_column_double(st, 2);
		coh[n] = sqlite3_column_type(st, 3) == SQLITE_NULL ? NAN : sqlite3_column_double(st, 3);
		n++;
	}
	sqlite3_finalize(st);
	sqlite3_close(d);
	return n;
}

#define MAXL 40000

static void test_uff58_round_trip(void **s)
{
	static struct uff58 ds[32];
	static double f[MAXL], mag[MAXL], ph[MAXL], coh[MAXL];
	char path[600];
	int n, frfs = 0, spectra = 0, cohs = 0;

	(void)s;
	snprintf(path, sizeof(path), "%s/run1.uff", dir);
	assert_int_equal(export_to("uff58", path), 0);
	n = uff_read(path, ds, 32);
	/* force spectrum; per response: spectrum, H1, coherence, H2, receptance */
	assert_int_equal(n, 1 + 2 * 5);
	for (int i = 0; i < n; i++) {
		struct uff58 *d = &ds[i];
		const char *qty;
		char qty_buf[64];
		int m;

		assert_int_equal(d->spacing, 1);
		assert_int_equal(d->spec[0], 18);			/* abscissa: frequency */
		assert_string_equal(d->units[0], "Hz");
		/* nodes: the file columns (axial 0, force 1, radial 2) + 1 */
		if (strcmp(d->rsp_name, "radial") == 0) {
			assert_int_equal(d->rsp_node, 3);
			assert_int_equal(d->rsp_dir, 3);
		} else if (strcmp(d->rsp_name, "axial") == 0) {
			assert_int_equal(d->rsp_node, 1);
			assert_int_equal(d->rsp_dir, 2);
		} else {
			assert_string_equal(d->rsp_name, "force");
			assert_int_equal(d->rsp_node, 2);
		}
		/* the quantity, from ID line 1 */
		{
			char ch[64], q[64];

			assert_int_equal(sscanf(d->id1, "%63s %63s", ch, q), 2);
			assert_string_equal(ch, d->rsp_name);
			snprintf(qty_buf, sizeof(qty_buf), "%s", strcmp(q, "coherence") == 0 ? "accelerance_h1" : q);
			qty = qty_buf;
		}
		if (d->func == 4) {
			frfs++;
			assert_int_equal(d->ord_type, 6);		/* complex double */
			assert_int_equal(d->spec[2], 13);		/* per excitation force */
			assert_int_equal(d->force_exp[2], 1);
			assert_string_equal(d->ref_name, "force");
			assert_int_equal(d->ref_node, 2);
			assert_int_equal(d->ref_dir, 3);
			if (strcmp(qty, "receptance_h1") == 0) {
				assert_int_equal(d->spec[1], 8);	/* displacement */
				assert_string_equal(d->units[1], "m");
			} else {
				assert_int_equal(d->spec[1], 12);	/* acceleration */
				assert_string_equal(d->units[1], "m/s^2");
			}
		} else if (d->func == 12) {
			spectra++;
			assert_int_equal(d->ord_type, 4);		/* real double */
			assert_int_equal(d->spec[1], strcmp(d->rsp_name, "force") == 0 ? 13 : 12);
			assert_int_equal(d->spec[2], 0);
			/* the stored quantity's unit: an amplitude per Hz */
			assert_string_equal(d->units[1], strcmp(d->rsp_name, "force") == 0 ? "N/Hz"
					    : "m/s^2/Hz");
		} else {
			assert_int_equal(d->func, 6);			/* coherence */
			assert_int_equal(d->ord_type, 4);
			cohs++;
		}
		m = stored(d->rsp_name, qty, f, mag, ph, coh, MAXL);
		assert_int_equal(m, d->npts);
		/* the abscissa: min + k inc (E13.5: 6 significant digits) */
		assert_near(d->xmin, f[0], 1e-5 * (f[1] - f[0]) + 1e-9);
		assert_near(d->dx, f[1] - f[0], 1e-5 * (f[1] - f[0]));
		for (int k = 0; k < m; k++) {
			double got = d->func == 4 ? hypot(d->v[2 * k], d->v[2 * k + 1]) : d->v[k];
			double want = d->func == 6 ? coh[k] : mag[k];

			if (!(fabs(got - want) <= 1e-6 * fabs(want)))
				fail_msg("dataset %d (%s %s) line %d: %.12g, stored %.12g", i + 1,
					 d->rsp_name, qty, k, got, want);
			if (d->func == 4 && k > 0) {	/* and the phase */
				double p = atan2(d->v[2 * k + 1], d->v[2 * k]) * 180 / M_PI;
				double dp = fmod(fabs(p - ph[k]) + 180, 360) - 180;

				assert_near(dp, 0, 1e-4);
			}
		}
		free(d->v);
	}
	assert_int_equal(frfs, 6);
	assert_int_equal(spectra, 3);
	assert_int_equal(cohs, 2);
}

static void test_csv_and_json(void **s)
{
	char csv[600], json[600], *t;
	long lines = 0, want;
	sqlite3 *d;
	sqlite3_stmt *st;

	(void)s;
	snprintf(csv, sizeof(csv), "%s/run1.csv", dir);
	snprintf(json, sizeof(json), "%s/run1.json", dir);
	assert_int_equal(export_to("csv", csv), 0);
	assert_int_equal(export_to("json", json), 0);
	t = h_slurp(csv);
	for (char *p = t; *p; p++)
		lines += *p == '\n';
	{
		const char *hdr = "channel,quantity,unit,frequency_hz,magnitude,phase_deg,coherence\n";

		assert_memory_equal(t, hdr, strlen(hdr));
	}
	free(t);
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	sqlite3_prepare_v2(d, "SELECT count(*) FROM spectrum_lines WHERE run_id = 1", -1, &st, NULL);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	want = sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	assert_int_equal(lines, 1 + want);
	/* JSON: valid, and the radial H1 peak magnitude equals the store's */
	t = h_slurp(json);
	assert_int_equal(sqlite3_prepare_v2(d,
			   "SELECT json_valid(?1), (SELECT max(m.value) FROM json_each(?1, '$.spectra') s,"
			   " json_each(s.value, '$.magnitude') m WHERE json_extract(s.value, '$.channel') = 'radial'"
			   " AND json_extract(s.value, '$.quantity') = 'accelerance_h1'),"
			   " (SELECT max(magnitude) FROM spectrum_lines WHERE run_id = 1 AND channel = 'radial'"
			   " AND quantity = 'accelerance_h1')", -1, &st, NULL), SQLITE_OK);
	sqlite3_bind_text(st, 1, t, -1, SQLITE_STATIC);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	assert_int_equal(sqlite3_column_int(st, 0), 1);
	assert_near(sqlite3_column_double(st, 1), sqlite3_column_double(st, 2),
		    1e-10 * sqlite3_column_double(st, 2));
	sqlite3_finalize(st);
	sqlite3_close(d);
	free(t);
}

/* ---- an independent UFF 55 reader ---------------------------------------- */

struct uff55 {
	char id1[81];
	int model, analysis, characteristic, specific, dtype, ndv;
	int nint, nreal, load, mode;
	double complex eig;
	int nnodes, node[8];
	double complex v[8][3];		/* x, y, z per node */
};

/* Read every dataset 55 of the file; returns how many (<= max). */
static int uff55_read(const char *path, struct uff55 *out, int max)
{
	FILE *f = fopen(path, "r");
	char line[256], prev[256] = "";
	int n = 0;

	assert_non_null(f);
	while (fgets(line, sizeof(line), f)) {
		struct uff55 *d;
		char rec[9][256];

		if (!(strncmp(prev, "    -1", 6) == 0 && strncmp(line, "    55", 6) == 0)) {
			snprintf(prev, sizeof(prev), "%s", line);
			continue;
		}
		prev[0] = '\0';
		assert_true(n < max);
		d = &out[n++];
		memset(d, 0, sizeof(*d));
		for (int r = 1; r <= 8; r++)
			assert_non_null(fgets(rec[r], sizeof(rec[r]), f));
		field(rec[1], 0, 80, d->id1);
		/* R6: 6I10 */
		d->model = (int)ifield(rec[6], 0, 10);
		d->analysis = (int)ifield(rec[6], 10, 10);
		d->characteristic = (int)ifield(rec[6], 20, 10);
		d->specific = (int)ifield(rec[6], 30, 10);
		d->dtype = (int)ifield(rec[6], 40, 10);
		d->ndv = (int)ifield(rec[6], 50, 10);
		/* R7: 8I10, R8: 6E13.5 */
		d->nint = (int)ifield(rec[7], 0, 10);
		d->nreal = (int)ifield(rec[7], 10, 10);
		d->load = (int)ifield(rec[7], 20, 10);
		d->mode = (int)ifield(rec[7], 30, 10);
		d->eig = dfield(rec[8], 0, 13) + I * dfield(rec[8], 13, 13);
		/* R9 (I10) and R10 (6E13.5) per node, until -1 */
		while (fgets(line, sizeof(line), f) && strncmp(line, "    -1", 6) != 0) {
			char vals[256];
			int k = d->nnodes++;

			assert_true(k < 8);
			d->node[k] = (int)ifield(line, 0, 10);
			assert_non_null(fgets(vals, sizeof(vals), f));
			for (int c = 0; c < 3; c++)
				d->v[k][c] = dfield(vals, 26 * c, 13) + I * dfield(vals, 26 * c + 13, 13);
		}
	}
	fclose(f);
	return n;
}

/*
 * UFF 55: one dataset per stored mode, complex eigenvalue and shape, read
 * back by the reader above: the eigenvalue gives the mode's frequency and
 * damping, each channel's node and direction (its column + 1; radial +Z,
 * axial +Y, the force channel none) holds its shape, to the 6 digits UFF
 * keeps. A run without modes is an error and leaves no file.
 */
static void test_uff55_modes(void **s)
{
	static struct uff55 ds[64];
	char path[600];
	sqlite3 *d;
	sqlite3_stmt *st;
	int n, checked = 0;

	(void)s;
	snprintf(path, sizeof(path), "%s/modes.uff", dir);
	assert_int_equal(export_to("uff55", path), 0);
	n = uff55_read(path, ds, 64);
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	assert_int_equal(n, h_sql_int(db, "SELECT count(*) FROM modes WHERE run_id = 1"));
	assert_true(n >= 5);
	sqlite3_prepare_v2(d, "SELECT m.frequency_hz, m.damping_ratio, s.magnitude, s.phase_deg, c.file_index,"
			      " c.name FROM modes m JOIN mode_shapes s ON s.run_id = m.run_id AND s.n = m.n"
			      " JOIN channels c ON c.run_id = m.run_id AND c.name = s.channel"
			      " WHERE m.run_id = 1 AND m.n = ?", -1, &st, NULL);
	for (int i = 0; i < n; i++) {
		const struct uff55 *u = &ds[i];
		double f = cabs(u->eig) / (2 * M_PI), zeta = -creal(u->eig) / cabs(u->eig);

		assert_int_equal(u->model, 1);
		assert_int_equal(u->analysis, 3);	/* complex eigenvalue, first order */
		assert_int_equal(u->characteristic, 2);	/* 3 DOF translation */
		assert_int_equal(u->dtype, 5);		/* complex */
		assert_int_equal(u->ndv, 3);
		assert_int_equal(u->nint, 2);
		assert_int_equal(u->nreal, 6);
		assert_int_equal(u->mode, i + 1);
		assert_non_null(strstr(u->id1, "mode"));
		sqlite3_reset(st);
		sqlite3_bind_int(st, 1, u->mode);
		while (sqlite3_step(st) == SQLITE_ROW) {
			double complex want = sqlite3_column_double(st, 2) *
					      cexp(I * sqlite3_column_double(st, 3) * M_PI / 180);
			const char *name = (const char *)sqlite3_column_text(st, 5);
			int node = sqlite3_column_int(st, 4) + 1, dirn = strcmp(name, "axial") == 0 ? 1 : 2;
			int k = -1;

			assert_near(f, sqlite3_column_double(st, 0), 1e-5 * f);
			assert_near(zeta, sqlite3_column_double(st, 1), 1e-4 * zeta + 1e-9);
			for (int j = 0; j < u->nnodes; j++)
				if (u->node[j] == node)
					k = j;
			assert_true(k >= 0);
			assert_true(cabs(u->v[k][dirn] - want) < 1e-5);
			assert_true(cabs(u->v[k][0]) == 0);	/* x is never used */
			checked++;
		}
	}
	sqlite3_finalize(st);
	sqlite3_close(d);
	assert_int_equal(checked, 2 * n);		/* two responses each */
}

static void test_export_errors(void **s)
{
	char path[600];
	char *nofmt[] = { impactctl, "--db", db, "export", "1", "-o", "/tmp/x", NULL };
	char *badfmt[] = { impactctl, "--db", db, "export", "1", "--format", "xls", "-o", "/tmp/x", NULL };
	char *norun[] = { impactctl, "--db", db, "export", "7", "--format", "csv", "-o", path, NULL };

	(void)s;
	assert_int_equal(export_to("csv", "/nonexistent-dir/out.csv"), 1);	/* cannot be written */
	assert_false(h_exists("/nonexistent-dir/out.csv"));
	assert_int_equal(h_run(nofmt, NULL, NULL), 2);
	assert_int_equal(h_run(badfmt, NULL, NULL), 2);
	snprintf(path, sizeof(path), "%s/none.csv", dir);
	assert_int_equal(h_run(norun, NULL, NULL), 1);
	assert_false(h_exists(path));
	{	/* modes asked of a run that has none */
		char mdb[600], *nomodes[] = { impactctl, "--db", mdb, "export", "1", "--format", "uff55",
					       "-o", path, NULL };
		sqlite3 *d;

		snprintf(mdb, sizeof(mdb), "%s/nomodes.db", dir);
		assert_int_equal(h_replay("wheel_2acc_51k2", "wheel_2acc_51k2.flac", mdb, NULL), 0);
		assert_int_equal(sqlite3_open(mdb, &d), SQLITE_OK);
		assert_int_equal(sqlite3_exec(d, "DELETE FROM mode_shapes; DELETE FROM modes;", NULL, NULL,
					      NULL), SQLITE_OK);
		sqlite3_close(d);
		snprintf(path, sizeof(path), "%s/none.uff", dir);
		assert_int_equal(h_run(nomodes, NULL, NULL), 1);
		assert_false(h_exists(path));
	}
}

/* The names of dir's entries, sorted, newline-joined, into buf [size: len]. */
static const char *entries(const char *d, char *buf, size_t len)
{
	struct dirent **e;
	int n = scandir(d, &e, NULL, alphasort);
	size_t k = 0;

	buf[0] = '\0';
	for (int i = 0; i < n; i++) {
		if (strcmp(e[i]->d_name, ".") != 0 && strcmp(e[i]->d_name, "..") != 0)
			k += (size_t)snprintf(buf + k, len > k ? len - k : 0, "%s\n", e[i]->d_name);
		free(e[i]);
	}
	free(e);
	return buf;
}

/*
 * -o names a regular file or nothing: a symlink, a FIFO or a directory is
 * refused and left as it is; the output is written beside it under a name
 * nobody can guess, and nothing else is left behind.
 */
static void test_export_targets(void **s)
{
	const char *d = h_tmpdir();
	char victim[600], link[600], fifo[600], out[600], before[2048], after[2048], *t;
	struct stat sb;
	FILE *f;

	(void)s;
	snprintf(victim, sizeof(victim), "%s/victim.txt", d);
	snprintf(link, sizeof(link), "%s/out.csv", d);
	snprintf(fifo, sizeof(fifo), "%s/out.fifo", d);
	snprintf(out, sizeof(out), "%s/subdir", d);
	assert_non_null(f = fopen(victim, "w"));
	fputs("keep me\n", f);
	fclose(f);
	assert_int_equal(symlink(victim, link), 0);
	assert_int_equal(mkfifo(fifo, 0600), 0);
	assert_int_equal(mkdir(out, 0700), 0);
	entries(d, before, sizeof(before));
	assert_int_equal(export_to("csv", link), 1);
	assert_int_equal(export_to("uff58", fifo), 1);
	assert_int_equal(export_to("json", out), 1);
	assert_string_equal(entries(d, after, sizeof(after)), before);	/* nothing new */
	assert_int_equal(lstat(link, &sb), 0);
	assert_true(S_ISLNK(sb.st_mode));	/* still the link */
	t = h_slurp(victim);
	assert_string_equal(t, "keep me\n");
	free(t);
	/* a regular file is replaced whole, and only it appears */
	unlink(link);
	assert_int_equal(export_to("csv", link), 0);
	assert_int_equal(lstat(link, &sb), 0);
	assert_true(S_ISREG(sb.st_mode));
	t = h_slurp(link);
	assert_memory_equal(t, "channel,quantity,unit,frequency_hz", 34);
	free(t);
	assert_string_equal(entries(d, after, sizeof(after)), "out.csv\nout.fifo\nsubdir\nvictim.txt\n");
	h_rmdir(d);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_uff58_round_trip),
		cmocka_unit_test(test_uff55_modes),
		cmocka_unit_test(test_csv_and_json),
		cmocka_unit_test(test_export_errors),
		cmocka_unit_test(test_export_targets),
	};

	return cmocka_run_group_tests_name("export", tests, setup, teardown);
}
