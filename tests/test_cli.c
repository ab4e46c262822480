/*
 * test_cli.c - the command-line contract and bad input.
 *
 * Every bad input gets a non-zero exit and a message naming the problem,
 * and leaves the database byte for byte as it was. The JSON outputs are
 * valid JSON (checked with SQLite's json_valid, an independent parser) and
 * carry the contract's keys.
 */
#include "harness.h"

#include <sndfile.h>
#include <math.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <time.h>
#include <sys/stat.h>
#include <unistd.h>

struct ctx {
	const char *dir;
	char db[512];
	char *db_bytes;		/* the database before the bad input */
	long db_len;
};

static char impactd[512], impactctl[512];

static char *read_bytes(const char *path, long *len)
{
	FILE *f = fopen(path, "rb");
	char *b;

	if (f == NULL)
		return NULL;
	fseek(f, 0, SEEK_END);
	*len = ftell(f);
	fseek(f, 0, SEEK_SET);
	b = malloc((size_t)*len + 1);
	if (fread(b, 1, (size_t)*len, f) != (size_t)*len)
		fail_msg("short read of %s", path);
	fclose(f);
	return b;
}

static void write_bytes(const char *path, const void *b, size_t n)
{
	FILE *f = fopen(path, "wb");

	assert_non_null(f);
	assert_int_equal(fwrite(b, 1, n, f), n);
	fclose(f);
}

static int replay_ok(const char *db)
{
	char file[1024], conf[1024];
	char *argv[] = { impactd, "--replay", file, "--config", conf, "--db", (char *)db,
			 "--wheel", "W-1", NULL };

	snprintf(file, sizeof(file), "%s/wheel_hammer_25k6.wav", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_hammer_25k6.conf", FIXTURE_DIR);
	return h_run(argv, NULL, NULL);
}

/* A database holding one good run, and a copy of its bytes. */
static int setup(void **state)
{
	static struct ctx c;

	snprintf(impactd, sizeof(impactd), "%s/impactd", BUILD_DIR);
	snprintf(impactctl, sizeof(impactctl), "%s/impactctl", BUILD_DIR);
	c.dir = h_tmpdir();
	snprintf(c.db, sizeof(c.db), "%s/runs.db", c.dir);
	if (replay_ok(c.db) != 0)
		return -1;
	c.db_bytes = read_bytes(c.db, &c.db_len);
	*state = &c;
	return 0;
}

static int teardown(void **state)
{
	struct ctx *c = *state;

	free(c->db_bytes);
	h_rmdir(c->dir);
	return 0;
}

static void assert_db_unchanged(const struct ctx *c)
{
	long len;
	char *now = read_bytes(c->db, &len);
	char wal[600];

	assert_non_null(now);
	assert_int_equal(len, c->db_len);
	assert_memory_equal(now, c->db_bytes, (size_t)len);
	free(now);
	/* nothing pending either: a reader may leave an empty WAL behind, never frames */
	snprintf(wal, sizeof(wal), "%s-wal", c->db);
	if (h_exists(wal)) {
		free(read_bytes(wal, &len));
		assert_int_equal(len, 0);
	}
}

/*
 * impactd --replay file [--config conf]: expect exit status `want` and
 * stderr containing n1 (and n2), and an unchanged database.
 */
static void expect_bad(struct ctx *c, const char *file, const char *conf, int want,
		       const char *n1, const char *n2)
{
	char err[600];
	char *argv[] = { impactd, "--replay", (char *)file, "--db", c->db, "--config",
			 (char *)conf, NULL };
	char *text;
	int rc;

	if (conf == NULL)
		argv[5] = NULL;
	snprintf(err, sizeof(err), "%s/stderr", c->dir);
	rc = h_run(argv, NULL, err);
	text = h_slurp(err);
	if (rc != want)
		fail_msg("%s: exit %d, expected %d; stderr: %s", file, rc, want, text);
	if (strstr(text, n1) == NULL || (n2 && strstr(text, n2) == NULL))
		fail_msg("%s: stderr '%s' lacks '%s' / '%s'", file, text, n1, n2 ? n2 : "");
	free(text);
	assert_db_unchanged(c);
}

/* A configuration that is no file, or names an empty path: exit 2, the store untouched. */
static void test_bad_configuration_files(void **state)
{
	struct ctx *c = *state;
	char file[1024], conf[600], link[600], fifo[600], err[600], *text;
	char *empty_db[] = { impactd, "--replay", file, "--db", "", NULL };

	snprintf(file, sizeof(file), "%s/wheel_hammer_25k6.wav", GEN_DIR);
	expect_bad(c, file, c->dir, 2, c->dir, "is a directory");
	expect_bad(c, file, "/dev/zero", 2, "/dev/zero: not a regular file", NULL);
	snprintf(link, sizeof(link), "%s/zero.conf", c->dir);
	assert_int_equal(symlink("/dev/zero", link), 0);
	expect_bad(c, file, link, 2, "not a regular file", NULL);
	snprintf(fifo, sizeof(fifo), "%s/conf.fifo", c->dir);
	assert_int_equal(mkfifo(fifo, 0600), 0);
	expect_bad(c, file, fifo, 2, "not a regular file", NULL);
	snprintf(conf, sizeof(conf), "%s/empty-db.conf", c->dir);
	write_bytes(conf, "[store]\ndb =\n", 13);
	expect_bad(c, file, conf, 2, ":2: [store] db: must not be empty", NULL);
	unlink(link);
	unlink(fifo);
	unlink(conf);

	/* a wheel id is checked where it comes in: one limit, no control character, UTF-8 */
	{
		static char longid[140];
		const char *ids[] = { "W\nimpactd: session stored as run 9", longid, "\xff\xfe" };
		const char *whys[] = { "--wheel: holds a control character", "--wheel: longer than 127 bytes",
				       "--wheel: is not valid UTF-8" };

		memset(longid, 'w', 128);
		for (int i = 0; i < 3; i++) {
			char *argv[] = { impactd, "--replay", file, "--db", c->db, "--wheel", (char *)ids[i],
					 NULL };

			snprintf(err, sizeof(err), "%s/stderr", c->dir);
			assert_int_equal(h_run(argv, NULL, err), 2);
			text = h_slurp(err);
			if (strstr(text, whys[i]) == NULL)
				fail_msg("'%s' lacks '%s'", text, whys[i]);
			free(text);
			assert_db_unchanged(c);
		}
	}

	/* --db "": never SQLite's private temporary database */
	snprintf(err, sizeof(err), "%s/stderr", c->dir);
	assert_int_equal(h_run(empty_db, NULL, err), 2);
	text = h_slurp(err);
	assert_non_null(strstr(text, "--db: must not be empty"));
	free(text);
	assert_db_unchanged(c);
}

/*
 * A pipeline that does not fit the memory there is says so, with its size,
 * and exits 1 (it used to exit with an empty stderr). Without sanitizers:
 * their shadow memory does not fit a small address space.
 */
static void test_out_of_memory_is_said(void **state)
{
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
	(void)state;
	skip();
#else
	struct ctx *c = *state;
	char conf[600], err[600], cmd[2400], *text;
	char *argv[] = { "/bin/sh", "-c", cmd, NULL };

	snprintf(conf, sizeof(conf), "%s/big.conf", c->dir);
	{
		const char *ini = "[acquisition]\nsample_rate = 25600\n[analysis]\nblock = 4194302\n";

		write_bytes(conf, ini, strlen(ini));
	}
	snprintf(cmd, sizeof(cmd), "ulimit -v 300000; exec '%s' --replay '%s/wheel_hammer_25k6.wav' "
		 "--config '%s' --db '%s'", impactd, GEN_DIR, conf, c->db);
	snprintf(err, sizeof(err), "%s/stderr", c->dir);
	assert_int_equal(h_run(argv, NULL, err), 1);
	text = h_slurp(err);
	if (strstr(text, "out of memory building the pipeline (about 383 MiB for 2 channels x 4194302 "
		    "frames)") == NULL)
		fail_msg("stderr: %s", text);
	free(text);
	assert_db_unchanged(c);
#endif
}

/* A failed command leaves nothing that was not there: no schema-only file, no -wal or -shm. */
static void test_failures_leave_no_files(void **state)
{
	struct ctx *c = *state;
	char fresh[600], foreign[600], side[700];
	char *reproc[] = { impactctl, "--db", fresh, "reprocess", "1", NULL };
	char *reader[] = { impactctl, "--db", foreign, "runs", NULL };
	sqlite3 *db;

	snprintf(fresh, sizeof(fresh), "%s/fresh.db", c->dir);
	assert_int_equal(h_run(reproc, NULL, NULL), 1);	/* no run 1: it made the file to look */
	assert_false(h_exists(fresh));
	snprintf(side, sizeof(side), "%s-wal", fresh);
	assert_false(h_exists(side));

	/* a database path that is a planted link, to an empty file or to nothing: no database is made */
	{
		char victim[600], link[600], ghost[600], file[1024];
		char *through[] = { impactd, "--replay", file, "--db", link, NULL };
		long len;

		snprintf(file, sizeof(file), "%s/wheel_hammer_25k6.wav", GEN_DIR);
		snprintf(victim, sizeof(victim), "%s/victim", c->dir);
		snprintf(link, sizeof(link), "%s/link.db", c->dir);
		snprintf(ghost, sizeof(ghost), "%s/ghost", c->dir);
		write_bytes(victim, "", 0);
		assert_int_equal(symlink(victim, link), 0);
		assert_int_equal(h_run(through, NULL, NULL), 1);
		free(read_bytes(victim, &len));
		assert_int_equal(len, 0);	/* still not a database */
		unlink(link);
		assert_int_equal(symlink(ghost, link), 0);
		assert_int_equal(h_run(through, NULL, NULL), 1);
		assert_false(h_exists(ghost));
		unlink(link);
		unlink(victim);
	}

	/* another program's database in WAL mode: refused, and left as it was */
	snprintf(foreign, sizeof(foreign), "%s/other.db", c->dir);
	assert_int_equal(sqlite3_open(foreign, &db), SQLITE_OK);
	assert_int_equal(sqlite3_exec(db, "PRAGMA journal_mode = WAL; CREATE TABLE t (x); "
				      "INSERT INTO t VALUES (1)", NULL, NULL, NULL), SQLITE_OK);
	sqlite3_close(db);	/* the last connection: -wal and -shm are gone */
	snprintf(side, sizeof(side), "%s-shm", foreign);
	assert_false(h_exists(side));
	assert_int_equal(h_run(reader, NULL, NULL), 1);
	assert_false(h_exists(side));
	snprintf(side, sizeof(side), "%s-wal", foreign);
	assert_false(h_exists(side));
}

static void test_bad_recordings(void **state)
{
	struct ctx *c = *state;
	char path[600], src[1024];
	char *bytes;
	long len;

	/* a missing file */
	snprintf(path, sizeof(path), "%s/missing.flac", c->dir);
	expect_bad(c, path, NULL, 1, path, "cannot open");

	/* a FIFO (it would be read twice: decoded, and hashed) and a directory, refused at once */
	snprintf(path, sizeof(path), "%s/rec.fifo", c->dir);
	assert_int_equal(mkfifo(path, 0600), 0);
	expect_bad(c, path, NULL, 1, path, "not a regular file");
	unlink(path);
	expect_bad(c, c->dir, NULL, 1, c->dir, "is a directory");

	/* an empty file */
	snprintf(path, sizeof(path), "%s/empty.wav", c->dir);
	write_bytes(path, "", 0);
	expect_bad(c, path, NULL, 1, path, "not a recording");

	/* random bytes */
	{
		unsigned char junk[65536];
		uint32_t x = 12345;

		for (size_t i = 0; i < sizeof(junk); i++) {
			x = x * 1103515245u + 12345u;
			junk[i] = (unsigned char)(x >> 16);
		}
		snprintf(path, sizeof(path), "%s/random.flac", c->dir);
		write_bytes(path, junk, sizeof(junk));
		expect_bad(c, path, NULL, 1, path, "not a recording");
	}

	/* a FLAC cut at 40 % of its bytes */
	snprintf(src, sizeof(src), "%s/wheel_2acc_51k2.flac", GEN_DIR);
	bytes = read_bytes(src, &len);
	assert_non_null(bytes);
	snprintf(path, sizeof(path), "%s/cut.flac", c->dir);
	write_bytes(path, bytes, (size_t)(len * 4 / 10));
	free(bytes);
	expect_bad(c, path, NULL, 1, path, "truncated");

	/*
	 * A WAV and a W64 cut short: libsndfile shortens their data to what is
	 * there, so they would replay as complete, shorter runs. 2 s of 2
	 * channels, 24-bit: 102400 frames declared, 6 bytes a frame.
	 */
	for (int w64 = 0; w64 < 2; w64++) {
		SF_INFO info = { .samplerate = 51200, .channels = 2,
				 .format = (w64 ? SF_FORMAT_W64 : SF_FORMAT_WAV) | SF_FORMAT_PCM_24 };
		static float b[2 * 102400];
		char cut[600], msg[128];
		SF_INFO got = { 0 };
		SNDFILE *sf;

		snprintf(path, sizeof(path), "%s/whole.%s", c->dir, w64 ? "w64" : "wav");
		assert_non_null(sf = sf_open(path, SFM_WRITE, &info));
		for (int k = 0; k < 2 * 102400; k++)
			b[k] = (float)(0.1 * sin(0.01 * k));
		assert_int_equal(sf_writef_float(sf, b, 102400), 102400);
		sf_close(sf);
		bytes = read_bytes(path, &len);
		snprintf(cut, sizeof(cut), "%s/cut.%s", c->dir, w64 ? "w64" : "wav");
		write_bytes(cut, bytes, 100000);
		free(bytes);
		assert_non_null(sf = sf_open(cut, SFM_READ, &got));	/* what is there, as read */
		sf_close(sf);
		assert_true(got.frames > 16000 && got.frames < 17000);
		snprintf(msg, sizeof(msg), "truncated: the header declares 102400 frames, the file holds %lld",
			 (long long)got.frames);
		expect_bad(c, cut, NULL, 1, cut, msg);
	}

	/* a sample-rate mismatch: a 25.6 kHz file, the default 51.2 kHz configuration */
	snprintf(path, sizeof(path), "%s/wheel_noisy_2acc_25k6.flac", GEN_DIR);
	expect_bad(c, path, NULL, 1, "sample rate is 25600 Hz", "sample_rate = 51200");
}

/* Write a float WAV of nch channels, n frames, rate; nan_at >= 0 puts a NaN there. */
static void write_wav(const char *path, int nch, int n, int rate, int nan_at)
{
	SF_INFO info = { .samplerate = rate, .channels = nch, .format = SF_FORMAT_WAV | SF_FORMAT_FLOAT };
	SNDFILE *sf = sf_open(path, SFM_WRITE, &info);
	float *b = calloc((size_t)(n * nch), sizeof(float));

	assert_non_null(sf);
	for (int k = 0; k < n * nch; k++)
		b[k] = (float)(0.001 * sin(0.01 * k));
	if (nan_at >= 0)
		b[nan_at * nch] = NAN;
	assert_int_equal(sf_writef_float(sf, b, n), n);
	sf_close(sf);
	free(b);
}

static void test_bad_content(void **state)
{
	struct ctx *c = *state;
	char path[600];

	snprintf(path, sizeof(path), "%s/mono.wav", c->dir);
	write_wav(path, 1, 51200, 51200, -1);
	expect_bad(c, path, NULL, 1, "has 1 channel", "[channel axial] index = 1");

	snprintf(path, sizeof(path), "%s/nan.wav", c->dir);
	write_wav(path, 2, 100000, 51200, 70000);
	expect_bad(c, path, NULL, 1, "frame 70000", "NaN");
}

/*
 * A hammer recording replayed with a configuration of its two
 * accelerometers only: stored (exit 0), and the hammer's column named as
 * not analysed, with what would read it.
 */
static void test_unused_columns_said(void **state)
{
	struct ctx *c = *state;
	char file[600], conf[600], db[600], err[600], *text;
	char *argv[] = { impactd, "--replay", file, "--config", conf, "--db", db, NULL };
	FILE *f;

	snprintf(file, sizeof(file), "%s/wheel_hammer_25k6.wav", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/two.conf", c->dir);
	snprintf(db, sizeof(db), "%s/two.db", c->dir);
	snprintf(err, sizeof(err), "%s/two.err", c->dir);
	assert_non_null(f = fopen(conf, "w"));
	fputs("[acquisition]\nsample_rate = 25600\n[channel radial]\nindex = 1\nsensitivity_mv_g = 10\n"
	      "[channel axial]\nindex = 2\nsensitivity_mv_g = 10\n[trigger]\nlevel = 20\n", f);
	fclose(f);
	assert_int_equal(h_run(argv, NULL, err), 0);
	text = h_slurp(err);
	if (!strstr(text, "wheel_hammer_25k6.wav: 1 of its 3 columns (index 0) is in no [channel] section:"
		    " not analysed (a hammer's column needs a [channel] with sensitivity_mv_n)"))
		fail_msg("stderr: %s", text);
	free(text);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM runs"), 1);
	unlink(db);
}

/*
 * impactctl impacts: each channel's peak in percent of its full scale is
 * the largest |sample| of the hit's record in the file itself (a 24-bit
 * file's full scale is the configuration's range_v), so the overload
 * shows at 100 % on the channel that clipped.
 */
static void test_impacts_peaks(void **state)
{
	struct ctx *c = *state;
	char file[600], conf[600], db[600], out[600], *text, *line;
	char *argv[] = { impactd, "--replay", file, "--config", conf, "--db", db, NULL };
	char *imp[] = { impactctl, "--db", db, "impacts", "1", "--csv", NULL };
	SF_INFO info = { 0 };
	SNDFILE *sf;
	float *x;
	int rows = 0, clipped = 0;

	snprintf(file, sizeof(file), "%s/wheel_2acc_51k2.flac", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_2acc_51k2.conf", FIXTURE_DIR);
	snprintf(db, sizeof(db), "%s/peaks.db", c->dir);
	snprintf(out, sizeof(out), "%s/impacts.csv", c->dir);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	assert_int_equal(h_run(imp, out, NULL), 0);
	assert_non_null(sf = sf_open(file, SFM_READ, &info));
	assert_non_null(x = malloc(sizeof(float) * 2 * (size_t)info.frames));
	assert_int_equal(sf_readf_float(sf, x, info.frames), info.frames);
	sf_close(sf);
	text = h_slurp(out);
	assert_non_null(strstr(text, ",peak_percent_fs_radial,peak_percent_fs_axial,"));
	for (line = strchr(text, '\n') + 1; *line; line = strchr(line, '\n') + 1) {
		const char *f[12] = { line };
		long long frame;
		double got[2];
		int n = 1;

		for (const char *p = line; *p && *p != '\n' && n < 12; p++)	/* no field is quoted */
			if (*p == ',')
				f[n++] = p + 1;
		assert_int_equal(n, 11);
		if (strncmp(f[4], "truncated,", 10) == 0)
			continue;
		frame = atoll(f[1]);
		got[0] = atof(f[8]);
		got[1] = atof(f[9]);
		for (int ch = 0; ch < 2; ch++) {	/* the record: 5 ms before the trigger, 32768 frames */
			double m = 0;

			for (long long k = frame - 256; k < frame - 256 + 32768 && k < info.frames; k++)
				m = fabs(x[2 * k + ch]) > m ? fabs(x[2 * k + ch]) : m;
			if (fabs(100 * m - got[ch]) > 0.002)
				fail_msg("frame %lld channel %d: %.3f %% FS, the file says %.4f", frame, ch,
					 got[ch], 100 * m);
			clipped += got[ch] >= 99.9;
		}
		rows++;
	}
	assert_true(rows >= 8);
	assert_true(clipped >= 1);	/* the fixture's overload */
	free(text);
	free(x);
	unlink(db);
}

static void test_bad_configuration(void **state)
{
	struct ctx *c = *state;
	char conf[600], file[1024];
	static const struct { const char *text, *n1, *n2; } cases[] = {
		{ "[analysis]\nfoo = 1\n", ":2: [analysis] foo", "unknown key" },
		{ "[analysis]\n\nblock = -4096\n", ":3: [analysis] block", "out of range" },
		{ "[trigger]\nlevel = loud\n", ":2: [trigger] level", "'loud' is not a number" },
	};

	snprintf(file, sizeof(file), "%s/wheel_2acc_51k2.flac", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/bad.conf", c->dir);
	for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
		write_bytes(conf, cases[i].text, strlen(cases[i].text));
		expect_bad(c, file, conf, 2, cases[i].n1, cases[i].n2);
	}
	/* --check-config reports the same; the shipped defaults cannot run a session (replay, no file) */
	{
		char *argv[] = { impactd, "--check-config", conf, NULL };
		char shipped[600], err[600], out[600], *t;
		static const struct { const char *text; int status; const char *says; } runs[] = {
			{ "[acquisition]\nfile = @\n", 0, "configuration is valid (checked against " },
			{ "[acquisition]\nfile = @\n\n[daemon]\nrecord = on\n", 1,
			  ":5: [daemon] record: on, with driver = replay" },
			{ "[acquisition]\nfile = @\n\n[channel third]\nindex = 2\nsensitivity_mv_g = 10\n", 1,
			  "has 2 channels, but [channel third] index = 2 needs 3" },
		};

		snprintf(err, sizeof(err), "%s/check.err", c->dir);
		snprintf(out, sizeof(out), "%s/check.out", c->dir);
		assert_int_equal(h_run(argv, NULL, NULL), 2);
		snprintf(shipped, sizeof(shipped), "%s/../config/impactd.conf", FIXTURE_DIR);
		argv[2] = shipped;
		assert_int_equal(h_run(argv, NULL, err), 1);
		t = h_slurp(err);
		assert_non_null(strstr(t, "impactd.conf:8: [acquisition] driver: replay, with no [acquisition] file"));
		free(t);
		argv[2] = conf;
		for (size_t i = 0; i < sizeof(runs) / sizeof(runs[0]); i++) {
			char text[2048];
			const char *at = strchr(runs[i].text, '@');

			snprintf(text, sizeof(text), "%.*s%s%s", (int)(at - runs[i].text), runs[i].text, file, at + 1);
			write_bytes(conf, text, strlen(text));
			if (h_run(argv, out, err) != runs[i].status)
				fail_msg("--check-config of %s: not %d: %s", text, runs[i].status, h_slurp(err));
			t = h_slurp(runs[i].status ? err : out);
			if (!strstr(t, runs[i].says))
				fail_msg("--check-config of %s: '%s' lacks '%s'", text, t, runs[i].says);
			free(t);
		}
	}
}

/* ---- impactctl ----------------------------------------------------------- */

static int ctl(struct ctx *c, const char *out, char *a1, char *a2, char *a3, char *a4, char *a5)
{
	char *argv[] = { impactctl, "--db", c->db, a1, a2, a3, a4, a5, NULL };

	return h_run(argv, out, NULL);
}

static void assert_json(const char *text)
{
	sqlite3 *db;
	sqlite3_stmt *st;

	sqlite3_open(":memory:", &db);
	sqlite3_prepare_v2(db, "SELECT json_valid(?)", -1, &st, NULL);
	sqlite3_bind_text(st, 1, text, -1, SQLITE_STATIC);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	if (sqlite3_column_int(st, 0) != 1)
		fail_msg("not valid JSON: %.300s", text);
	sqlite3_finalize(st);
	sqlite3_close(db);
}

/*
 * The most digits after the point of any number that follows "key": in the
 * JSON text, and that every such number appears in the CSV text too.
 */
static int json_decimals(const char *json, const char *csv, const char *key)
{
	char pat[64];
	int most = -1;

	snprintf(pat, sizeof(pat), "\"%s\": ", key);
	for (const char *p = strstr(json, pat); p; p = strstr(p + 1, pat)) {
		const char *v = p + strlen(pat), *dot;
		size_t len = strspn(v, "-0123456789.eE+");
		char num[64];
		int d = 0;

		if (len == 0 || len >= sizeof(num))
			continue;	/* null */
		memcpy(num, v, len);
		num[len] = '\0';
		dot = memchr(v, '.', len);
		if (dot)
			d = (int)(len - (size_t)(dot + 1 - v));
		if (!strstr(csv, num))
			fail_msg("%s: %s is not in the CSV", key, num);
		most = d > most ? d : most;
	}
	return most;
}

/* JSON numbers carry the digits their quantity has, the CSV's, not %.10g's. */
static void test_json_digits(void **state)
{
	struct ctx *c = *state;
	char out[600], csvf[600];
	char *t, *csv;

	snprintf(out, sizeof(out), "%s/out", c->dir);
	snprintf(csvf, sizeof(csvf), "%s/out.csv", c->dir);
	assert_int_equal(ctl(c, out, "peaks", "1", "--json", NULL, NULL), 0);
	assert_int_equal(ctl(c, csvf, "peaks", "1", "--csv", NULL, NULL), 0);
	t = h_slurp(out);
	csv = h_slurp(csvf);
	assert_int_equal(json_decimals(t, csv, "frequency_hz"), 4);	/* 0.1 mHz */
	assert_int_equal(json_decimals(t, csv, "level_db"), 3);
	free(t);
	free(csv);
	assert_int_equal(ctl(c, out, "impacts", "1", "--json", NULL, NULL), 0);
	assert_int_equal(ctl(c, csvf, "impacts", "1", "--csv", NULL, NULL), 0);
	t = h_slurp(out);
	csv = h_slurp(csvf);
	assert_int_equal(json_decimals(t, csv, "time_s"), 6);		/* 1 us, a fifth of a frame */
	assert_int_equal(json_decimals(t, csv, "double_hit_ratio"), 4);
	free(t);
	free(csv);
}

static void test_impactctl_contract(void **state)
{
	struct ctx *c = *state;
	char out[600];
	char *t;

	snprintf(out, sizeof(out), "%s/out", c->dir);
	assert_int_equal(ctl(c, out, "runs", "--json", NULL, NULL, NULL), 0);
	t = h_slurp(out);
	assert_json(t);
	for (const char *k = "\"id\"\0\"wheel\"\0\"source\"\0\"sample_rate\"\0\"block\"\0\"accepted\"\0"
			     "\"rejected\"\0"; *k; k += strlen(k) + 1)
		assert_non_null(strstr(t, k));
	assert_non_null(strstr(t, "\"wheel\": \"W-1\""));
	free(t);

	assert_int_equal(ctl(c, out, "impacts", "1", "--json", NULL, NULL), 0);
	t = h_slurp(out);
	assert_json(t);
	assert_non_null(strstr(t, "\"status\": \"accepted\""));
	assert_non_null(strstr(t, "\"reason\": \"double_hit\""));
	assert_non_null(strstr(t, "\"reason\": null"));
	assert_non_null(strstr(t, "\"time_s\""));
	assert_non_null(strstr(t, "\"index\": 1"));
	free(t);

	assert_int_equal(ctl(c, out, "peaks", "1", "--json", NULL, NULL), 0);
	t = h_slurp(out);
	assert_json(t);
	assert_non_null(strstr(t, "\"kind\": \"peak\""));
	assert_non_null(strstr(t, "\"kind\": \"antiresonance\""));
	assert_non_null(strstr(t, "\"damping_ratio\""));
	assert_non_null(strstr(t, "\"channel\": \"radial\""));
	free(t);

	/* with a force channel the default spectrum is H1, with phase and coherence */
	assert_int_equal(ctl(c, out, "spectrum", "1", "--channel", "radial", "--csv"), 0);
	t = h_slurp(out);
	assert_memory_equal(t, "frequency_hz,magnitude,phase_deg,coherence\n", 43);
	free(t);
	assert_int_equal(ctl(c, out, "spectrum", "1", "--channel", "radial", "--json"), 0);
	t = h_slurp(out);
	assert_json(t);
	free(t);

	/* a human table by default */
	assert_int_equal(ctl(c, out, "peaks", "1", NULL, NULL, NULL), 0);
	t = h_slurp(out);
	assert_non_null(strstr(t, "frequency [Hz]"));
	free(t);
}

/* impactctl as a table of commands: their own options, their usage, no silent extras. */
static void test_impactctl_command_table(void **state)
{
	struct ctx *c = *state;
	char out[600], err[600], *t;
	static const struct {
		const char *args[6];
		int status;
		const char *stream;	/* "out" or "err" */
		const char *text;
	} cases[] = {
		{ { "--db", "@", "runs", "--band", "1:2" }, 2, "err", "--band does not apply to runs" },
		{ { "--db", "@", "show", "1", "--csv" }, 2, "err", "--csv does not apply to show" },
		{ { "--db", "@", "plot", "1", "--band=1:2", "-o" }, 2, "err", "does not apply to plot" },
		{ { "--db", "@", "peaks", "--tolerance", "3" }, 2, "err", "--tolerance does not apply to peaks" },
		{ { "--db", "@", "spectrum", "1", "--channel" }, 2, "err", "--channel needs a value" },
		{ { "help", "runs" }, 0, "out", "usage: impactctl runs [--wheel ID]" },
		{ { "peaks", "--help" }, 0, "out", "usage: impactctl peaks RUN [--json|--csv]" },
		{ { "help" }, 0, "out", "  reject-last [--json]\n" },
		{ { "help", "frob" }, 2, "err", "unknown command 'frob'" },
		/* no --db: the configuration's, and where it came from */
		{ { "runs" }, 1, "err", "none.db: [store] db of " },
	};

	snprintf(out, sizeof(out), "%s/out", c->dir);
	snprintf(err, sizeof(err), "%s/err", c->dir);
	{
		char conf[600];
		FILE *f;

		snprintf(conf, sizeof(conf), "%s/system.conf", c->dir);
		f = fopen(conf, "w");
		fprintf(f, "[store]\ndb = %s/none.db\n", c->dir);
		fclose(f);
		setenv("IMPACTD_CONF", conf, 1);
	}
	for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
		char *argv[8] = { impactctl };
		int n = 1;

		for (int k = 0; k < 6 && cases[i].args[k]; k++)
			argv[n++] = strcmp(cases[i].args[k], "@") ? (char *)cases[i].args[k] : c->db;
		if (h_run(argv, out, err) != cases[i].status)
			fail_msg("impactctl %s %s: exit status is not %d", argv[1], argv[2] ? argv[2] : "",
				 cases[i].status);
		t = h_slurp(strcmp(cases[i].stream, "out") ? err : out);
		if (strstr(t, cases[i].text) == NULL)
			fail_msg("impactctl %s %s: '%s' lacks '%s'", argv[1], argv[2] ? argv[2] : "", t,
				 cases[i].text);
		free(t);
	}
	unsetenv("IMPACTD_CONF");
}

static void test_impactctl_errors(void **state)
{
	struct ctx *c = *state;
	char err[600], *t;
	char *argv_missing[] = { impactctl, "--db", "/nonexistent/x.db", "runs", NULL };

	snprintf(err, sizeof(err), "%s/err", c->dir);
	assert_int_equal(ctl(c, NULL, "impacts", "99", NULL, NULL, NULL), 1);	/* no such run */
	assert_int_equal(ctl(c, NULL, "spectrum", "1", "--channel", "nope", NULL), 1);
	assert_int_equal(ctl(c, NULL, "spectrum", "1", "--channel", "radial", NULL), 0);
	assert_int_equal(ctl(c, NULL, "impacts", "x1", NULL, NULL, NULL), 2);	/* not a run id */
	assert_int_equal(ctl(c, NULL, "spectrum", "1", "--channel", "radial", "--quantity=speed"), 2);
	assert_int_equal(ctl(c, NULL, "spectrum", "1", "--channel", "radial", "--band=5000:100"), 2);
	assert_int_equal(ctl(c, NULL, "spectrum", "1", "--channel", "radial", "--band=low:high"), 2);
	assert_int_equal(ctl(c, NULL, "spectrum", "1", "--channel", "radial", "--band=100"), 2);
	assert_int_equal(ctl(c, NULL, "frobnicate", NULL, NULL, NULL, NULL), 2);
	assert_int_equal(h_run(argv_missing, NULL, err), 1);
	t = h_slurp(err);
	assert_non_null(strstr(t, "/nonexistent/x.db"));
	free(t);
	/* a file that is not an impactd database */
	{
		char foreign[600];
		char *argv[] = { impactctl, "--db", foreign, "runs", NULL };

		snprintf(foreign, sizeof(foreign), "%s/foreign.db", c->dir);
		write_bytes(foreign, "hello, this is not SQLite at all, just some text\n", 50);
		assert_int_equal(h_run(argv, NULL, err), 1);
	}
	assert_db_unchanged(c);
}

/* The length of the JSON array text. */
static long scalar_json_len(const char *text)
{
	sqlite3 *m;
	sqlite3_stmt *st;
	long n;

	sqlite3_open(":memory:", &m);
	sqlite3_prepare_v2(m, "SELECT json_array_length(?)", -1, &st, NULL);
	sqlite3_bind_text(st, 1, text, -1, SQLITE_STATIC);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	n = sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	sqlite3_close(m);
	return n;
}

static long long scalar(const char *dbpath, const char *sql)
{
	sqlite3 *db;
	sqlite3_stmt *st;
	long long v;

	assert_int_equal(sqlite3_open_v2(dbpath, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) != SQLITE_OK)
		fail_msg("%s: %s", sql, sqlite3_errmsg(db));
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	v = sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	sqlite3_close(db);
	return v;
}

/* A wheel id that looks like SQL is stored and found as it is. */
static void test_wheel_id_is_data(void **state)
{
	struct ctx *c = *state;
	char file[1024], conf[1024], db2[600], out[600], *t;
	char *argv[] = { impactd, "--replay", file, "--config", conf, "--db", db2, "--wheel",
			 "x' OR 1=1 --", NULL };
	char *q[] = { impactctl, "--db", db2, "runs", "--wheel", "x' OR 1=1 --", "--json", NULL };
	char *q2[] = { impactctl, "--db", db2, "runs", "--wheel", "x", "--json", NULL };

	snprintf(file, sizeof(file), "%s/wheel_wear_0.flac", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_wear_0.conf", FIXTURE_DIR);
	snprintf(db2, sizeof(db2), "%s/inj.db", c->dir);
	snprintf(out, sizeof(out), "%s/inj.json", c->dir);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	assert_int_equal(h_run(q, out, NULL), 0);
	t = h_slurp(out);
	assert_int_equal(scalar_json_len(t), 2);
	assert_non_null(strstr(t, "\"wheel\": \"x' OR 1=1 --\""));
	free(t);
	assert_int_equal(h_run(q2, out, NULL), 0);
	t = h_slurp(out);
	assert_int_equal(scalar_json_len(t), 0);
	free(t);
}

/* averages = 3: the first three good hits are averaged, later good ones are not used. */
static void test_averages_target(void **state)
{
	struct ctx *c = *state;
	char file[1024], conf[1024], db[600];
	char *argv[] = { impactd, "--replay", file, "--config", conf, "--db", db,
			 "--set", "analysis.averages=3", NULL };

	snprintf(file, sizeof(file), "%s/wheel_2acc_51k2.flac", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_2acc_51k2.conf", FIXTURE_DIR);
	snprintf(db, sizeof(db), "%s/avg.db", c->dir);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	assert_int_equal(scalar(db, "SELECT accepted FROM runs"), 3);
	assert_int_equal(scalar(db, "SELECT averages_target FROM runs"), 3);
	/* hits at 0.5, 2.0 and 5.0 s are the three; 9.0, 10.5 and 12.0 s come after */
	assert_int_equal(scalar(db, "SELECT count(*) FROM hits WHERE status = 'accepted'"
				    " AND time_s < 5.1"), 3);
	assert_int_equal(scalar(db, "SELECT count(*) FROM hits WHERE reason = 'not_used'"
				    " AND time_s > 8.9 AND time_s < 12.1"), 3);
	assert_int_equal(scalar(db, "SELECT count(*) FROM hits WHERE reason = 'double_hit'"), 1);
}

/* The stored hash is the SHA-256 that sha256sum computes. */
static void test_source_hash(void **state)
{
	struct ctx *c = *state;
	char file[1024], out[600], *t;
	char *argv[] = { "/usr/bin/sha256sum", file, NULL };
	sqlite3 *db;
	sqlite3_stmt *st;

	snprintf(file, sizeof(file), "%s/wheel_hammer_25k6.wav", GEN_DIR);
	snprintf(out, sizeof(out), "%s/sum", c->dir);
	assert_int_equal(h_run(argv, out, NULL), 0);
	t = h_slurp(out);
	assert_int_equal(sqlite3_open_v2(c->db, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	sqlite3_prepare_v2(db, "SELECT source_sha256, source FROM runs WHERE id = 1", -1, &st, NULL);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	assert_memory_equal(sqlite3_column_text(st, 0), t, 64);
	assert_string_equal((const char *)sqlite3_column_text(st, 1), file);
	sqlite3_finalize(st);
	sqlite3_close(db);
	free(t);
}

/*
 * The stored hash is of the bytes analysed: a file written to while a
 * --realtime replay reads it gets no hash (a warning says why), not the
 * hash of what it held before; a file left alone gets its own.
 */
static void test_hash_is_of_what_was_read(void **state)
{
	struct ctx *c = *state;
	char file[600], db[600], err[600], *t;
	char *argv[] = { impactd, "--replay", file, "--db", db, "--realtime", NULL };
	struct timespec nap = { 0, 700 * 1000000L };
	int pid, st, fd;

	snprintf(file, sizeof(file), "%s/rewritten.wav", c->dir);
	snprintf(db, sizeof(db), "%s/hash.db", c->dir);
	snprintf(err, sizeof(err), "%s/hash.err", c->dir);
	write_wav(file, 2, 2 * 51200, 51200, -1);
	pid = h_spawn(argv, NULL, err, NULL);
	nanosleep(&nap, NULL);
	assert_true((fd = open(file, O_WRONLY)) >= 0);	/* in place, mid-run */
	assert_int_equal(pwrite(fd, "\x11\x22\x33\x44", 4, 300000), 4);
	close(fd);
	assert_int_equal(waitpid(pid, &st, 0), pid);
	assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
	assert_int_equal(h_sql_int(db, "SELECT source_sha256 IS NULL FROM runs WHERE id = 1"), 1);
	t = h_slurp(err);
	assert_non_null(strstr(t, "the file changed while it was read: no hash is stored"));
	free(t);
}

/* --realtime paces delivery at the file's rate: a 2 s file takes about 2 s. */
static void test_realtime_pacing(void **state)
{
	struct ctx *c = *state;
	char file[600], db[600];
	char *argv[] = { impactd, "--replay", file, "--db", db, "--realtime", NULL };
	struct timespec t0, t1;
	double dt;

	snprintf(file, sizeof(file), "%s/two_seconds.wav", c->dir);
	snprintf(db, sizeof(db), "%s/rt.db", c->dir);
	write_wav(file, 2, 2 * 51200, 51200, -1);
	clock_gettime(CLOCK_MONOTONIC, &t0);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	clock_gettime(CLOCK_MONOTONIC, &t1);
	dt = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
	if (dt < 1.95 || dt > 4.0)
		fail_msg("--realtime replay of 2 s took %.3f s", dt);
	argv[5] = NULL;		/* and without it, much faster than real time */
	clock_gettime(CLOCK_MONOTONIC, &t0);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	clock_gettime(CLOCK_MONOTONIC, &t1);
	dt = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
	assert_true(dt < 1.5);
}

/* A damaged database file: a clear error naming it, never a crash. */
static void test_corrupt_database(void **state)
{
	struct ctx *c = *state;
	char bad[600], err[600];
	char *argv[] = { impactctl, "--db", bad, "runs", NULL };
	char *argv2[] = { impactctl, "--db", bad, "spectrum", "1", "--channel", "radial", NULL };
	char *bytes, *t;
	long len;

	snprintf(bad, sizeof(bad), "%s/corrupt.db", c->dir);
	snprintf(err, sizeof(err), "%s/err", c->dir);
	bytes = read_bytes(c->db, &len);
	for (long i = 4096; i < len; i++)	/* keep the header page, garble the rest */
		bytes[i] = (char)(i * 7919 % 251);
	write_bytes(bad, bytes, (size_t)len);
	free(bytes);
	assert_int_equal(h_run(argv, NULL, err), 1);
	t = h_slurp(err);
	assert_non_null(strstr(t, bad));
	free(t);
	assert_int_equal(h_run(argv2, NULL, err), 1);
	/* and a database truncated to half */
	bytes = read_bytes(c->db, &len);
	write_bytes(bad, bytes, (size_t)len / 2);
	free(bytes);
	assert_true(h_run(argv2, NULL, err) == 1 || h_run(argv2, NULL, err) == 0);
	assert_int_equal(h_run(argv, NULL, err) < 128, 1);	/* no signal: no crash */
}

/* Readers work while impactd writes (WAL, read-only opens, a busy timeout). */
static void test_read_while_writing(void **state)
{
	struct ctx *c = *state;
	char db2[600], file[1024], conf[1024], out[600];
	char *writer[] = { impactd, "--replay", file, "--config", conf, "--db", db2, NULL };
	char *reader[] = { impactctl, "--db", db2, "runs", "--json", NULL };
	pid_t pid;
	int st, reads = 0;

	snprintf(db2, sizeof(db2), "%s/busy.db", c->dir);
	snprintf(out, sizeof(out), "%s/busy.json", c->dir);
	snprintf(file, sizeof(file), "%s/wheel_hammer_float_51k2.wav", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_hammer_float_51k2.conf", FIXTURE_DIR);
	assert_int_equal(h_run(writer, NULL, NULL), 0);		/* run 1 */
	pid = fork();
	assert_true(pid >= 0);
	if (pid == 0) {
		int nul = open("/dev/null", O_WRONLY);

		dup2(nul, 1);
		dup2(nul, 2);
		execv(impactd, writer);
		_exit(127);
	}
	/* read until the writer is done, and at least 10 times */
	for (;;) {
		int done = waitpid(pid, &st, WNOHANG) == pid;
		char *t;
		long n;

		assert_int_equal(h_run(reader, out, NULL), 0);
		t = h_slurp(out);
		n = scalar_json_len(t);
		assert_true(n == 1 || n == 2);			/* never half a run */
		free(t);
		reads++;
		if (done && reads >= 10)
			break;
	}
	assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_bad_recordings),
		cmocka_unit_test(test_bad_content),
		cmocka_unit_test(test_unused_columns_said),
		cmocka_unit_test(test_impacts_peaks),
		cmocka_unit_test(test_bad_configuration),
		cmocka_unit_test(test_bad_configuration_files),
		cmocka_unit_test(test_failures_leave_no_files),
		cmocka_unit_test(test_out_of_memory_is_said),
		cmocka_unit_test(test_impactctl_contract),
		cmocka_unit_test(test_json_digits),
		cmocka_unit_test(test_impactctl_errors),
		cmocka_unit_test(test_impactctl_command_table),
		cmocka_unit_test(test_averages_target),
		cmocka_unit_test(test_source_hash),
		cmocka_unit_test(test_hash_is_of_what_was_read),
		cmocka_unit_test(test_realtime_pacing),
		cmocka_unit_test(test_corrupt_database),
		cmocka_unit_test(test_wheel_id_is_data),
		cmocka_unit_test(test_read_while_writing),
	};

	return cmocka_run_group_tests_name("cli", tests, setup, teardown);
}
