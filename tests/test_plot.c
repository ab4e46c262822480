/*
 * test_plot.c - impactctl plot: PNG and SVG checked as images. The PNG is
 * decoded here (zlib, and the PNG row filters written from the format):
 * its size, and that it is not blank - a good share of its pixels are
 * neither the white background nor one flat colour. The SVG must parse as
 * XML (libxml2) with an <svg> root and drawn paths. Bad input: an unknown
 * extension, an unwritable path, a missing channel.
 */
#include "harness.h"

#include <sqlite3.h>

#include <libxml/parser.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

static const char *dir;
static char db[600], impactctl[512];

static int setup(void **state)
{
	(void)state;
	dir = h_tmpdir();
	snprintf(db, sizeof(db), "%s/plot.db", dir);
	snprintf(impactctl, sizeof(impactctl), "%s/impactctl", BUILD_DIR);
	return h_replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", db, NULL) == 0 ? 0 : -1;
}

static int teardown(void **state)
{
	(void)state;
	h_rmdir(dir);
	return 0;
}

static int plot(const char *out, const char *a1, const char *a2, const char *a3)
{
	char *argv[] = { impactctl, "--db", db, "plot", "1", "-o", (char *)out, (char *)a1,
			 (char *)a2, (char *)a3, NULL };

	return h_run(argv, NULL, NULL);
}

static uint32_t be32(const unsigned char *p)
{
	return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
}

static int paeth(int a, int b, int c)
{
	int p = a + b - c, pa = abs(p - a), pb = abs(p - b), pc = abs(p - c);

	return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

static int red_row = -1, red_runs;	/* png_check: count the runs of red pixels in this row */
static int nwant, want[8][3];		/* png_check: count the pixels of these colours (+-12) */
static long got[8];

/* Decode an 8-bit RGB(A) PNG: width, height, and the share of non-white pixels. */
static void png_check(const char *path, int *w, int *h, double *inked)
{
	FILE *f = fopen(path, "rb");
	unsigned char *buf, *idat = NULL, *raw;
	long len, ni = 0;
	int depth, ctype, bpp;
	uLongf rawlen;
	long ink = 0;

	assert_non_null(f);
	fseek(f, 0, SEEK_END);
	len = ftell(f);
	fseek(f, 0, SEEK_SET);
	buf = malloc((size_t)len);
	assert_int_equal(fread(buf, 1, (size_t)len, f), len);
	fclose(f);
	assert_memory_equal(buf, "\x89PNG\r\n\x1a\n", 8);
	assert_memory_equal(buf + 12, "IHDR", 4);
	*w = (int)be32(buf + 16);
	*h = (int)be32(buf + 20);
	depth = buf[24];
	ctype = buf[25];
	assert_int_equal(depth, 8);
	assert_true(ctype == 2 || ctype == 6);
	bpp = ctype == 6 ? 4 : 3;
	idat = malloc((size_t)len);
	for (long p = 8; p + 12 <= len;) {
		uint32_t n = be32(buf + p);

		if (memcmp(buf + p + 4, "IDAT", 4) == 0) {
			memcpy(idat + ni, buf + p + 8, n);
			ni += n;
		}
		p += 12 + (long)n;
	}
	rawlen = (uLongf)(*h) * (uLongf)(1 + *w * bpp);
	raw = malloc(rawlen);
	assert_int_equal(uncompress(raw, &rawlen, idat, (uLong)ni), Z_OK);
	assert_int_equal(rawlen, (uLongf)(*h) * (uLongf)(1 + *w * bpp));
	/* undo the row filters in place, then count pixels that are not white */
	for (int y = 0; y < *h; y++) {
		unsigned char *row = raw + (size_t)y * (size_t)(1 + *w * bpp), *px = row + 1;
		unsigned char *up = y ? raw + (size_t)(y - 1) * (size_t)(1 + *w * bpp) + 1 : NULL;
		int type = row[0];

		for (int i = 0; i < *w * bpp; i++) {
			int a = i >= bpp ? px[i - bpp] : 0, b = up ? up[i] : 0, c = up && i >= bpp ? up[i - bpp] : 0;

			switch (type) {
			case 1: px[i] = (unsigned char)(px[i] + a); break;
			case 2: px[i] = (unsigned char)(px[i] + b); break;
			case 3: px[i] = (unsigned char)(px[i] + (a + b) / 2); break;
			case 4: px[i] = (unsigned char)(px[i] + paeth(a, b, c)); break;
			default: break;
			}
		}
		for (int x = 0; x < *w; x++) {
			if (px[x * bpp] < 200 || px[x * bpp + 1] < 200 || px[x * bpp + 2] < 200)
				ink++;
			for (int c = 0; c < nwant; c++)
				got[c] += abs(px[x * bpp] - want[c][0]) <= 12 &&
					  abs(px[x * bpp + 1] - want[c][1]) <= 12 &&
					  abs(px[x * bpp + 2] - want[c][2]) <= 12;
		}
		for (int x = 0, in = 0; y == red_row && x < *w; x++) {
			int red = px[x * bpp] > 150 && px[x * bpp] - px[x * bpp + 1] > 50 &&
				  px[x * bpp] - px[x * bpp + 2] > 50;	/* anti-aliased lines too */

			red_runs += red && !in;
			in = red;
		}
	}
	*inked = (double)ink / ((double)*w * *h);
	free(buf);
	free(idat);
	free(raw);
}

static void test_png(void **s)
{
	char out[600];
	int w, h;
	double inked;

	(void)s;
	snprintf(out, sizeof(out), "%s/h1.png", dir);
	assert_int_equal(plot(out, NULL, NULL, NULL), 0);
	png_check(out, &w, &h, &inked);
	assert_int_equal(w, 1200);
	assert_int_equal(h, 800);
	/* curves, axes, labels: more than 1 %, far from all */
	assert_true(inked > 0.01 && inked < 0.6);
	/* a log axis, the axial channel's acceleration spectrum */
	snprintf(out, sizeof(out), "%s/axial.png", dir);
	assert_int_equal(plot(out, "--channel", "axial", "--log"), 0);
	png_check(out, &w, &h, &inked);
	assert_true(inked > 0.01);
}

static void test_svg(void **s)
{
	char out[600];
	xmlDocPtr doc;
	xmlNodePtr root;
	int paths = 0;

	(void)s;
	snprintf(out, sizeof(out), "%s/h1.svg", dir);
	assert_int_equal(plot(out, "--quantity", "receptance_h1", NULL), 0);
	doc = xmlReadFile(out, NULL, XML_PARSE_NONET | XML_PARSE_HUGE);
	assert_non_null(doc);
	root = xmlDocGetRootElement(doc);
	assert_non_null(root);
	assert_string_equal((const char *)root->name, "svg");
	for (xmlNodePtr n = root; n;) {		/* count <path> elements, depth first */
		if (n->type == XML_ELEMENT_NODE && strcmp((const char *)n->name, "path") == 0)
			paths++;
		if (n->children)
			n = n->children;
		else {
			while (n && !n->next)
				n = n->parent;
			if (n)
				n = n->next;
		}
	}
	assert_true(paths > 10);
	xmlFreeDoc(doc);
	xmlCleanupParser();
}

/* impactctl model --plot: the paper's Figs. 8, 11 and 6 */
static void test_model_figures(void **s)
{
	static const char *const args[3][4] = {
		{ "--receptance", "radial", NULL, NULL },
		{ "--receptance", "axial", NULL, NULL },
		{ "--sweep", "tread_thickness=0.04:0.08:0.0025", NULL, NULL },
	};
	char out[600];
	int w, h;
	double inked;

	(void)s;
	for (int i = 0; i < 3; i++) {
		char *argv[] = { impactctl, "model", (char *)args[i][0], (char *)args[i][1], "--plot", out, NULL };

		snprintf(out, sizeof(out), "%s/fig%d.png", dir, i);
		assert_int_equal(h_run(argv, NULL, NULL), 0);
		png_check(out, &w, &h, &inked);
		assert_int_equal(w, 1200);
		assert_int_equal(h, 800);
		assert_true(inked > 0.01 && inked < 0.6);
	}
	{
		char *bad[] = { impactctl, "model", "--sweep", "colour=1:2:1", "--plot", out, NULL };

		snprintf(out, sizeof(out), "%s/bad.png", dir);
		assert_int_equal(h_run(bad, NULL, NULL), 1);
		assert_false(h_exists(out));
	}
}

/*
 * The stabilisation chart: the fitted modes are red lines from order 0 up,
 * so a row of pixels just above the bottom axis (model order 0.4, below any
 * pole) crosses one red line per mode the store holds; the chart adds ink.
 * A run stored without modes has no chart to draw, and says so.
 */
static void test_stability_chart(void **s)
{
	char out[600], plain[600], exe[512], rdb[600];
	int w, h;
	double inked, plain_inked;
	long long modes = h_sql_int(db, "SELECT count(*) FROM modes WHERE run_id = 1 AND frequency_hz <= 5000");

	(void)s;
	assert_true(modes >= 10);
	snprintf(out, sizeof(out), "%s/stability.png", dir);
	snprintf(plain, sizeof(plain), "%s/plain.png", dir);
	assert_int_equal(plot(plain, NULL, NULL, NULL), 0);
	png_check(plain, &w, &h, &plain_inked);
	assert_int_equal(plot(out, "--stability", NULL, NULL), 0);
	red_row = 800 - (int)(0.12 * 800) - 4;	/* the viewport's bottom is at 12 % */
	red_runs = 0;
	png_check(out, &w, &h, &inked);
	red_row = -1;
	assert_int_equal(red_runs, modes);
	assert_true(inked > plain_inked);
	/* no chart: a run whose modes were taken out, as an older store's are */
	snprintf(rdb, sizeof(rdb), "%s/nochart.db", dir);
	assert_int_equal(h_replay("wheel_2acc_51k2", "wheel_2acc_51k2.flac", rdb, NULL), 0);
	{
		char *pl[] = { exe, "--db", rdb, "plot", "1", "--stability", "-o", out, NULL };
		char err[600];
		char *text;
		sqlite3 *d;

		assert_int_equal(sqlite3_open(rdb, &d), SQLITE_OK);
		assert_int_equal(sqlite3_exec(d, "DELETE FROM stability; DELETE FROM mode_shapes;"
					      " DELETE FROM modes;", NULL, NULL, NULL), SQLITE_OK);
		sqlite3_close(d);
		snprintf(exe, sizeof(exe), "%s", impactctl);
		snprintf(err, sizeof(err), "%s/nochart.err", dir);
		unlink(out);
		assert_int_equal(h_run(pl, NULL, err), 1);
		text = h_slurp(err);
		assert_non_null(strstr(text, "run 1 has no stabilisation chart"));
		free(text);
		assert_false(h_exists(out));
	}
}

/*
 * --labels: every peak and model line gets its frequency: more ink than
 * without. --phase: a panel more for an FRF, refused for a spectrum.
 */
static void test_labels(void **s)
{
	char out[600], plain[600];
	int w, h;
	double inked, plain_inked;

	(void)s;
	snprintf(plain, sizeof(plain), "%s/nolabels.png", dir);
	snprintf(out, sizeof(out), "%s/labels.png", dir);
	assert_int_equal(plot(plain, NULL, NULL, NULL), 0);
	png_check(plain, &w, &h, &plain_inked);
	assert_int_equal(plot(out, "--labels", NULL, NULL), 0);
	png_check(out, &w, &h, &inked);
	if (!(inked > plain_inked * 1.02))
		fail_msg("labelled %.5f of the pixels inked, unlabelled %.5f", inked, plain_inked);
	/* --phase: the FRF's phase in a panel of its own; a spectrum has none, and says so */
	snprintf(out, sizeof(out), "%s/phase.png", dir);
	assert_int_equal(plot(out, "--phase", NULL, NULL), 0);
	png_check(out, &w, &h, &inked);
	assert_true(inked > plain_inked * 1.05);
	snprintf(out, sizeof(out), "%s/nophase.png", dir);
	assert_int_equal(plot(out, "--phase", "--quantity", "acceleration_spectrum"), 1);
	assert_false(h_exists(out));
}

/*
 * Several runs on one figure (the wear series): each curve drawn in its
 * colour of Okabe and Ito's palette, in order; the options that draw one
 * run's marks are refused with several.
 */
static void test_overlay(void **s)
{
	static const int okabe_ito[3][3] = { { 230, 159, 0 }, { 86, 180, 233 }, { 0, 158, 115 } };
	char wdb[600], out[600], err[600], *text;
	char *argv[] = { impactctl, "--db", wdb, "plot", "1", "2", "3", "--channel", "radial", "-o", out,
			 NULL, NULL };
	int w, h;
	double inked;

	(void)s;
	snprintf(wdb, sizeof(wdb), "%s/wear.db", dir);
	snprintf(out, sizeof(out), "%s/overlay.png", dir);
	snprintf(err, sizeof(err), "%s/overlay.err", dir);
	for (int i = 0; i < 3; i++) {
		char name[32], file[48];

		snprintf(name, sizeof(name), "wheel_wear_%d", i);
		snprintf(file, sizeof(file), "wheel_wear_%d.flac", i);
		assert_int_equal(h_replay(name, file, wdb, "W-WEAR"), 0);
	}
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	nwant = 3;
	memcpy(want, okabe_ito, sizeof(okabe_ito));
	memset(got, 0, sizeof(got));
	png_check(out, &w, &h, &inked);
	nwant = 0;
	for (int c = 0; c < 3; c++)
		if (got[c] < 500)	/* a curve and its key line, each run's */
			fail_msg("run %d's colour: %ld pixels", c + 1, got[c]);
	argv[11] = "--stability";
	unlink(out);
	assert_int_equal(h_run(argv, NULL, err), 1);
	text = h_slurp(err);
	assert_non_null(strstr(text, "draw one run"));
	free(text);
	assert_false(h_exists(out));
}

/* A PDF to hand over: a PDF file (its header, one page, its end marker). */
static void test_pdf(void **s)
{
	char out[600], *b;
	long len;
	FILE *f;

	(void)s;
	snprintf(out, sizeof(out), "%s/h1.pdf", dir);
	assert_int_equal(plot(out, NULL, NULL, NULL), 0);
	assert_non_null(f = fopen(out, "rb"));
	fseek(f, 0, SEEK_END);
	len = ftell(f);
	rewind(f);
	assert_true(len > 5000);
	assert_non_null(b = malloc((size_t)len));
	assert_int_equal(fread(b, 1, (size_t)len, f), (size_t)len);
	fclose(f);
	assert_int_equal(memcmp(b, "%PDF-", 5), 0);
	assert_non_null(memmem(b, (size_t)len, "/Type /Page", 11));
	assert_non_null(memmem(b + len - 64, 64, "%%EOF", 5));
	free(b);
}

static void test_plot_errors(void **s)
{
	char out[600];

	(void)s;
	snprintf(out, sizeof(out), "%s/h1.gif", dir);
	assert_int_equal(plot(out, NULL, NULL, NULL), 1);		/* unknown format */
	assert_false(h_exists(out));
	assert_int_equal(plot("/nonexistent-dir/h1.png", NULL, NULL, NULL), 1);
	assert_false(h_exists("/nonexistent-dir/h1.png"));
	snprintf(out, sizeof(out), "%s/none.png", dir);
	assert_int_equal(plot(out, "--channel", "lateral", NULL), 1);	/* no such channel */
	assert_int_equal(plot(out, "--quantity", "nonsense", NULL), 2);	/* no such quantity */
	assert_false(h_exists(out));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_png),
		cmocka_unit_test(test_svg),
		cmocka_unit_test(test_model_figures),
		cmocka_unit_test(test_stability_chart),
		cmocka_unit_test(test_labels),
		cmocka_unit_test(test_overlay),
		cmocka_unit_test(test_pdf),
		cmocka_unit_test(test_plot_errors),
	};

	return cmocka_run_group_tests_name("plot", tests, setup, teardown);
}
