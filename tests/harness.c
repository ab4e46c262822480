/*
 * harness.c - shared helpers of the cmocka tests (see harness.h).
 */
#include "harness.h"
#include "pgserver.h"
#include "cfg.h"
#include "recblob.h"
#include "spec.h"

#include <errno.h>
#include <stdbool.h>
#include <netinet/in.h>
#include <arpa/inet.h>
#include <fcntl.h>
#include <ini.h>
#include <math.h>
#include <sqlite3.h>
#include <signal.h>
#include <sndfile.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

const char *h_tmpdir(void)
{
	static char slots[8][64];
	static int next;
	char *d = slots[next++ % 8];

	snprintf(d, 64, "/tmp/impactd-test-XXXXXX");
	if (mkdtemp(d) == NULL)
		fail_msg("mkdtemp: %s", strerror(errno));
	return d;
}

void h_rmdir(const char *dir)
{
	char cmd[512];

	if (dir == NULL || strncmp(dir, "/tmp/impactd-test-", 18) != 0)
		return;
	snprintf(cmd, sizeof(cmd), "rm -rf '%s'", dir);
	if (system(cmd) != 0)
		fprintf(stderr, "warning: could not remove %s\n", dir);
}

int h_run(char *const argv[], const char *out_path, const char *err_path)
{
	posix_spawn_file_actions_t fa;
	pid_t pid;
	int st, rc;

	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_addopen(&fa, 1, out_path ? out_path : "/dev/null",
					 O_WRONLY | O_CREAT | O_TRUNC, 0644);
	posix_spawn_file_actions_addopen(&fa, 2, err_path ? err_path : "/dev/null",
					 O_WRONLY | O_CREAT | O_TRUNC, 0644);
	rc = posix_spawn(&pid, argv[0], &fa, NULL, argv, environ);
	posix_spawn_file_actions_destroy(&fa);
	if (rc != 0)
		fail_msg("spawn %s: %s", argv[0], strerror(rc));
	while (waitpid(pid, &st, 0) < 0)
		if (errno != EINTR)
			fail_msg("waitpid: %s", strerror(errno));
	return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

int h_spawn(char *const argv[], const char *out_path, const char *err_path, const char *extra_env)
{
	posix_spawn_file_actions_t fa;
	size_t n = 0;
	char **envp;
	pid_t pid;
	int rc;

	while (environ[n])
		n++;
	envp = calloc(n + 2, sizeof(*envp));
	if (envp == NULL)
		fail_msg("out of memory");
	memcpy(envp, environ, n * sizeof(*envp));
	envp[n] = (char *)extra_env;
	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_addopen(&fa, 1, out_path ? out_path : "/dev/null",
					 O_WRONLY | O_CREAT | O_TRUNC, 0644);
	posix_spawn_file_actions_addopen(&fa, 2, err_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
	rc = posix_spawn(&pid, argv[0], &fa, NULL, argv, envp);
	posix_spawn_file_actions_destroy(&fa);
	free(envp);
	if (rc != 0)
		fail_msg("spawn %s: %s", argv[0], strerror(rc));
	return (int)pid;
}

/* impactctl OPT WHERE ARGS...: as h_impactctl. */
static int impactctl_at(const char *opt, const char *where, const char *dir, char **out, char **err,
			char *const args[])
{
	char exe[512], o[512], e[512];
	char *argv[16] = { exe, (char *)opt, (char *)where };
	int n = 3, rc;

	for (; args[n - 3] && n < 15; n++)
		argv[n] = args[n - 3];
	argv[n] = NULL;
	snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
	snprintf(o, sizeof(o), "%s/ctl.out", dir);
	snprintf(e, sizeof(e), "%s/ctl.err", dir);
	rc = h_run(argv, o, e);
	*out = h_slurp(o);
	if (err)
		*err = h_slurp(e);
	return rc;
}

int h_impactctl(const char *sock, const char *dir, char **out, char **err, char *const args[])
{
	return impactctl_at("--socket", sock, dir, out, err, args);
}

int h_impactctl_db(const char *db, const char *dir, char **out, char **err, char *const args[])
{
	return impactctl_at("--db", db, dir, out, err, args);
}

int h_ctl_connect(const char *path, const char *req)
{
	struct sockaddr_un sa = { .sun_family = AF_UNIX };
	int fd = socket(AF_UNIX, SOCK_STREAM, 0);
	size_t n = strlen(req);

	if (strlen(path) >= sizeof(sa.sun_path))
		fail_msg("%s: socket path too long", path);
	memcpy(sa.sun_path, path, strlen(path) + 1);
	if (fd < 0 || connect(fd, (struct sockaddr *)&sa, sizeof(sa)) != 0)
		fail_msg("%s: cannot connect: %s", path, strerror(errno));
	if (send(fd, req, n, MSG_NOSIGNAL) != (ssize_t)n)
		fail_msg("%s: cannot send: %s", path, strerror(errno));
	return fd;
}

const char *h_next_line(int fd, char *buf, size_t len, int timeout_ms)
{
	size_t n = 0;

	while (n + 1 < len) {
		struct pollfd p = { .fd = fd, .events = POLLIN };

		if (poll(&p, 1, timeout_ms) <= 0 || recv(fd, buf + n, 1, 0) != 1)
			break;
		if (buf[n] == '\n') {
			buf[n] = '\0';
			return buf;
		}
		n++;
	}
	buf[0] = '\0';
	return buf;
}

void h_wait_line(int fd, const char *needle, int timeout_ms)
{
	char buf[2048];

	for (;;) {
		const char *l = h_next_line(fd, buf, sizeof(buf), timeout_ms);

		if (l[0] == '\0')
			fail_msg("no line with '%s'", needle);
		if (strstr(l, needle))
			return;
	}
}

int h_sim_start(const char *data_path, int nch, char *const *extra, int *port)
{
	char nchs[8], py[1024], line[32] = "";
	char *argv[32] = { "/usr/bin/python3", py, "--channels", nchs, "--data", (char *)data_path };
	posix_spawn_file_actions_t fa;
	pid_t pid;
	int fd[2], n = 6;
	FILE *f;

	for (int i = 0; extra && extra[i] && n < 31; i++)
		argv[n++] = extra[i];
	argv[n] = NULL;
	snprintf(py, sizeof(py), "%s/tests/fake_iiod.py", SRC_DIR);
	snprintf(nchs, sizeof(nchs), "%d", nch);
	if (pipe(fd) != 0)
		fail_msg("pipe: %s", strerror(errno));
	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
	posix_spawn_file_actions_addclose(&fa, fd[0]);
	posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
	if (posix_spawn(&pid, argv[0], &fa, NULL, argv, environ) != 0)
		fail_msg("cannot start %s", py);
	posix_spawn_file_actions_destroy(&fa);
	close(fd[1]);
	f = fdopen(fd[0], "r");
	if (f == NULL || fgets(line, sizeof(line), f) == NULL)
		fail_msg("the simulator did not start");
	fclose(f);
	*port = atoi(line);
	if (*port <= 0)
		fail_msg("the simulator printed no port");
	return (int)pid;
}

void h_sim_stop(int pid)
{
	if (pid > 0) {
		kill(pid, SIGTERM);
		waitpid(pid, NULL, 0);
	}
}

void h_kill(int pid)
{
	if (pid > 0 && kill(pid, 0) == 0) {
		kill(pid, SIGKILL);
		waitpid(pid, NULL, 0);
	}
}

int h_replay(const char *name, const char *file, const char *db, const char *wheel)
{
	char exe[512], path[1024], conf[1024];
	char *argv[] = { exe, "--replay", path, "--config", conf, "--db", (char *)db, "--wheel",
			 (char *)wheel, NULL };

	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(path, sizeof(path), "%s/%s", GEN_DIR, file);
	snprintf(conf, sizeof(conf), "%s/%s.conf", FIXTURE_DIR, name);
	if (wheel == NULL)
		argv[7] = NULL;
	return h_run(argv, NULL, NULL);
}

/* record_floats(data): a stored record's values (recblob.h), its channels' float32 back to back. */
static void record_floats(sqlite3_context *cx, int argc, sqlite3_value **argv)
{
	const void *blob = sqlite3_value_blob(argv[0]);
	size_t len = (size_t)sqlite3_value_bytes(argv[0]);
	struct recblob_info info;
	struct recblob *rb;
	float *x;

	(void)argc;
	if (recblob_info(blob, len, &info) < 0) {
		sqlite3_result_error(cx, "record_floats: not a record blob", -1);
		return;
	}
	if (recblob_create(&rb, info.nch, info.frames, 48000) < 0 ||
	    (x = sqlite3_malloc64(sizeof(float) * info.nch * info.frames)) == NULL)
		fail_msg("record_floats: out of memory");
	if (recblob_decode(rb, blob, len, x) < 0)
		sqlite3_result_error(cx, "record_floats: the record does not decode", -1);
	else
		sqlite3_result_blob64(cx, x, sizeof(float) * info.nch * info.frames, SQLITE_TRANSIENT);
	sqlite3_free(x);
	recblob_destroy(rb);
}

static sqlite3 *open_ro(const char *path)
{
	sqlite3 *d;

	if (sqlite3_open_v2(path, &d, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK)
		fail_msg("%s: cannot open", path);
	sqlite3_busy_timeout(d, 5000);	/* as impactctl waits out a writer's checkpoint */
	sqlite3_create_function(d, "record_floats", 1, SQLITE_UTF8 | SQLITE_DETERMINISTIC, NULL,
				record_floats, NULL, NULL);
	return d;
}

void h_spectrum_is_average_of(const char *db, const char *conf, long long run, const int *hits,
			      int nhits)
{
	static struct cfg c;
	struct spec *sp;
	struct spec_params p;
	float *rec = NULL;
	double *amp = NULL;
	struct recblob *rb = NULL;
	sqlite3 *d;
	sqlite3_stmt *q;
	size_t bins = 0, nb;

	if (cfg_load(&c, conf) < 0)
		fail_msg("%s: cannot load", conf);
	nb = c.an.block / 2 + 1;
	p = (struct spec_params){ .nfft = c.an.block, .rate = c.acq.sample_rate, .nch = c.nch,
				  .force_ch = c.force_ch,
				  .pre = (size_t)llround(c.trig.pretrigger * c.acq.sample_rate),
				  .window = c.an.window == CFG_WIN_EXP ? SPEC_WIN_EXP : SPEC_WIN_RECT,
				  .exp_end = c.an.exp_end, .force_window = c.an.force_window };
	if (spec_create(&sp, &p) < 0 || recblob_create(&rb, c.nch, c.an.block, c.acq.sample_rate) < 0 ||
	    (rec = malloc(sizeof(float) * c.nch * c.an.block)) == NULL ||
	    (amp = malloc(sizeof(double) * nb)) == NULL)
		fail_msg("h_spectrum_is_average_of: out of memory");
	if (sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK ||
	    sqlite3_prepare_v2(d, "SELECT data FROM hit_records WHERE run_id = ? AND hit_idx = ?", -1, &q,
			       NULL) != SQLITE_OK)
		fail_msg("%s: cannot read the records", db);
	for (int i = 0; i < nhits; i++) {
		sqlite3_bind_int64(q, 1, run);
		sqlite3_bind_int(q, 2, hits[i]);
		if (sqlite3_step(q) != SQLITE_ROW ||
		    recblob_decode(rb, sqlite3_column_blob(q, 0), (size_t)sqlite3_column_bytes(q, 0), rec) < 0)
			fail_msg("run %lld hit %d: no record", run, hits[i]);
		sqlite3_reset(q);
		spec_add(sp, rec);
	}
	recblob_destroy(rb);
	sqlite3_finalize(q);
	if (spec_get_amplitude(sp, 0, amp) < 0)
		fail_msg("no average");
	if (sqlite3_prepare_v2(d, "SELECT b.bin, b.magnitude FROM spectra s JOIN spectrum_bins b"
			       " ON b.spectrum_id = s.id JOIN channels c ON c.run_id = s.run_id"
			       " AND c.name = s.channel WHERE s.run_id = ? AND c.position = 0"
			       " AND s.quantity IN ('acceleration_spectrum', 'force_spectrum')"
			       " ORDER BY b.bin", -1, &q, NULL) != SQLITE_OK)
		fail_msg("%s: %s", db, sqlite3_errmsg(d));
	sqlite3_bind_int64(q, 1, run);
	while (sqlite3_step(q) == SQLITE_ROW) {
		int k = sqlite3_column_int(q, 0);
		double m = sqlite3_column_double(q, 1);

		if (memcmp(&m, &amp[k], sizeof(m)) != 0)
			fail_msg("bin %d: stored %.17g, average of the hits %.17g", k, m, amp[k]);
		bins++;
	}
	if (bins != nb)
		fail_msg("run %lld: %zu bins stored, %zu expected", run, bins, nb);
	sqlite3_finalize(q);
	sqlite3_close(d);
	spec_destroy(sp);
	free(rec);
	free(amp);
}

int h_http_connect(int port)
{
	struct sockaddr_in sa = { .sin_family = AF_INET, .sin_port = htons((uint16_t)port) };
	int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);

	inet_pton(AF_INET, "127.0.0.1", &sa.sin_addr);
	assert_true(fd >= 0);
	assert_int_equal(connect(fd, (struct sockaddr *)&sa, sizeof(sa)), 0);
	return fd;
}

/* Is buf [n] a whole answer: its headers, and as much body as Content-Length says? */
static bool http_whole(const char *buf, size_t n)
{
	const char *end = strstr(buf, "\r\n\r\n"), *cl = strcasestr(buf, "\r\nContent-Length: ");

	(void)n;
	return end && cl && cl < end && (size_t)(buf + n - (end + 4)) >= strtoul(cl + 18, NULL, 10);
}

int h_http_raw(int port, const char *raw, size_t len, char **answer)
{
	size_t n = 0, cap = 1 << 16;
	char *buf = malloc(cap);
	int fd = h_http_connect(port), code = 0;

	assert_non_null(buf);
	assert_true(write(fd, raw, len) == (ssize_t)len);
	for (;;) {
		struct pollfd p = { .fd = fd, .events = POLLIN };
		ssize_t r;

		assert_true(poll(&p, 1, 10000) == 1);
		if ((r = read(fd, buf + n, cap - n - 1)) <= 0)
			break;
		n += (size_t)r;
		buf[n] = '\0';
		if (n + 1 == cap)
			assert_non_null(buf = realloc(buf, cap *= 2));
		if (http_whole(buf, n))
			break;
	}
	close(fd);
	buf[n] = '\0';
	sscanf(buf, "HTTP/1.%*d %d", &code);
	*answer = buf;
	return code;
}

int h_http(int port, const char *method, const char *path, const char *tok, char **body)
{
	char req[1024], *all, *b;
	int n = snprintf(req, sizeof(req), "%s %s HTTP/1.1\r\nHost: 127.0.0.1\r\n%s%s%sConnection: close\r\n\r\n",
			 method, path, tok ? "X-Impactd-Token: " : "", tok ? tok : "", tok ? "\r\n" : "");
	int code = h_http_raw(port, req, (size_t)n, &all);

	b = strstr(all, "\r\n\r\n");
	*body = strdup(b ? b + 4 : "");
	free(all);
	return code;
}

/* The page's daemon on fixtures/NAME.conf, its source file FILE or (port > 0) the simulator. */
static int page_daemon(struct h_daemon *d, const char *name, const char *file, int port)
{
	char exe[512], src[700], source[700], *text, *at;
	char *argv[] = { exe, "--config", d->conf, "--socket", d->sock, NULL };
	FILE *f;

	snprintf(d->sock, sizeof(d->sock), "%s/d.sock", h_dir);
	snprintf(d->conf, sizeof(d->conf), "%s/d.conf", h_dir);
	snprintf(d->db, sizeof(d->db), "%s/d.db", h_dir);
	snprintf(d->errlog, sizeof(d->errlog), "%s/d.err", h_dir);
	snprintf(src, sizeof(src), "%s/%s.conf", FIXTURE_DIR, name);
	if (port > 0)
		snprintf(source, sizeof(source), "driver = iio\nuri = ip:127.0.0.1:%d\ndevice = cf_axi_adc\n",
			 port);
	else
		snprintf(source, sizeof(source), "file = %s/%s\n", GEN_DIR, file);
	if ((text = h_slurp(src)) == NULL || (at = strstr(text, "[acquisition]\n")) == NULL ||
	    (f = fopen(d->conf, "w")) == NULL)
		return -1;
	at += strlen("[acquisition]\n");
	fprintf(f, "%.*s%s%s\n[daemon]\nhttp = 127.0.0.1:0\nwww = %s/www\n[store]\ndb = %s\n",
		(int)(at - text), text, source, at, SRC_DIR, d->db);
	fclose(f);
	free(text);
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	d->pid = h_spawn(argv, NULL, d->errlog, NULL);
	return h_web_address(d->sock, d->url, sizeof(d->url), d->token, sizeof(d->token), &d->port);
}

int h_page_daemon(struct h_daemon *d, const char *name, const char *file)
{
	return page_daemon(d, name, file, 0);
}

int h_page_daemon_iio(struct h_daemon *d, const char *name, int port)
{
	return page_daemon(d, name, NULL, port);
}

void h_fixture_counts(const char *file, int nch, const char *out_path)
{
	char path[1024];
	SF_INFO info = { 0 };
	SNDFILE *sf;
	FILE *out;
	int32_t buf[16 * 1024];
	sf_count_t n;

	snprintf(path, sizeof(path), "%s/%s", GEN_DIR, file);
	assert_non_null(sf = sf_open(path, SFM_READ, &info));
	assert_int_equal(info.channels, nch);
	assert_int_equal(info.format & SF_FORMAT_SUBMASK, SF_FORMAT_PCM_24);
	assert_non_null(out = fopen(out_path, "wb"));
	while ((n = sf_readf_int(sf, buf, 1024)) > 0) {
		for (sf_count_t k = 0; k < nch * n; k++)
			buf[k] >>= 8;		/* libsndfile gives 24-bit samples << 8 */
		assert_int_equal(fwrite(buf, sizeof(int32_t), (size_t)(nch * n), out), (size_t)(nch * n));
	}
	fclose(out);
	sf_close(sf);
}

char *h_browser_dom(const char *url)
{
	char exe[64] = "/usr/bin/chromium", page[600], out[700], profile[700], err[700];
	char *argv[] = { exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
			 profile, "--virtual-time-budget=10000", "--dump-dom", page, NULL };
	char *dom;

	if (!h_exists(exe))
		fail_msg("chromium is not installed: make deps installs it");
	snprintf(page, sizeof(page), "%s", url);
	snprintf(profile, sizeof(profile), "--user-data-dir=%s/chromium", h_dir);
	snprintf(out, sizeof(out), "%s/dom.html", h_dir);
	snprintf(err, sizeof(err), "%s/chromium.err", h_dir);
	assert_int_equal(h_run(argv, out, err), 0);
	dom = h_slurp(out);
	assert_non_null(dom);
	return dom;
}

int h_web_address(const char *sock, char *url, size_t ulen, char *token, size_t tlen, int *port)
{
	char path[1100];
	FILE *f;

	snprintf(path, sizeof(path), "%s.web", sock);
	for (int i = 0; i < 200 && !h_exists(path); i++)
		usleep(50000);
	if ((f = fopen(path, "r")) == NULL)
		return -1;
	if (!fgets(url, (int)ulen, f) || !fgets(token, (int)tlen, f)) {
		fclose(f);
		return -1;
	}
	fclose(f);
	url[strcspn(url, "\n")] = token[strcspn(token, "\n")] = '\0';
	return sscanf(url, "http://127.0.0.1:%d/", port) == 1 && strlen(token) == 32 ? 0 : -1;
}

const char *h_dir;

int h_dir_setup(void **state)
{
	(void)state;
	h_dir = h_tmpdir();
	return 0;
}

int h_dir_teardown(void **state)
{
	(void)state;
	h_rmdir(h_dir);
	return 0;
}

long long h_sql_int(const char *path, const char *sql)
{
	sqlite3 *d;
	sqlite3_stmt *st;
	long long v = -1;

	d = open_ro(path);
	if (sqlite3_prepare_v2(d, sql, -1, &st, NULL) != SQLITE_OK)
		fail_msg("%s: %s", sql, sqlite3_errmsg(d));
	if (sqlite3_step(st) == SQLITE_ROW)
		v = sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	sqlite3_close(d);
	return v;
}

long h_same_rows(const char *db, const char *sql, long long a, long long b)
{
	sqlite3 *d;
	sqlite3_stmt *x, *y;
	long rows = 0;

	d = open_ro(db);
	if (sqlite3_prepare_v2(d, sql, -1, &x, NULL) != SQLITE_OK ||
	    sqlite3_prepare_v2(d, sql, -1, &y, NULL) != SQLITE_OK)
		fail_msg("%s: %s", sql, sqlite3_errmsg(d));
	sqlite3_bind_int64(x, 1, a);
	sqlite3_bind_int64(y, 1, b);
	for (;;) {
		int rx = sqlite3_step(x), ry = sqlite3_step(y);

		if (rx != ry)
			fail_msg("%s: runs %lld and %lld have different row counts", sql, a, b);
		if (rx != SQLITE_ROW)
			break;
		rows++;
		for (int c = 0; c < sqlite3_column_count(x); c++) {
			int bx = sqlite3_column_bytes(x, c), by = sqlite3_column_bytes(y, c);

			if (sqlite3_column_type(x, c) != sqlite3_column_type(y, c))
				fail_msg("%s: column %d: types differ", sql, c);
			if (sqlite3_column_type(x, c) == SQLITE_FLOAT) {
				double u = sqlite3_column_double(x, c), v = sqlite3_column_double(y, c);

				if (memcmp(&u, &v, sizeof(u)) != 0)
					fail_msg("%s: column %d: %.17g vs %.17g", sql, c, u, v);
			} else if (bx != by || (bx && memcmp(sqlite3_column_blob(x, c),
							     sqlite3_column_blob(y, c), (size_t)bx) != 0)) {
				fail_msg("%s: column %d differs", sql, c);
			}
		}
	}
	sqlite3_finalize(x);
	sqlite3_finalize(y);
	sqlite3_close(d);
	return rows;
}

char *h_slurp(const char *path)
{
	FILE *f = fopen(path, "rb");
	char *buf;
	long n;

	if (f == NULL)
		return NULL;
	fseek(f, 0, SEEK_END);
	n = ftell(f);
	fseek(f, 0, SEEK_SET);
	buf = malloc((size_t)n + 1);
	if (buf == NULL || fread(buf, 1, (size_t)n, f) != (size_t)n) {
		fclose(f);
		free(buf);
		return NULL;
	}
	buf[n] = '\0';
	fclose(f);
	return buf;
}

int h_exists(const char *path)
{
	struct stat sb;

	return stat(path, &sb) == 0;
}

static int saved_fd = -1;
static char cap_path[64];

void h_stderr_begin(void)
{
	int fd;

	snprintf(cap_path, sizeof(cap_path), "/tmp/impactd-stderr-XXXXXX");
	fd = mkstemp(cap_path);
	if (fd < 0)
		fail_msg("mkstemp: %s", strerror(errno));
	fflush(stderr);
	saved_fd = dup(2);
	dup2(fd, 2);
	close(fd);
}

const char *h_stderr_end(void)
{
	static char text[8192];
	char *s;

	fflush(stderr);
	dup2(saved_fd, 2);
	close(saved_fd);
	s = h_slurp(cap_path);
	unlink(cap_path);
	snprintf(text, sizeof(text), "%s", s ? s : "");
	free(s);
	return text;
}

/* ---- fixture truth ---------------------------------------------------- */

int h_fix_channel(const struct h_fix *f, const char *name)
{
	for (int i = 0; i < f->nch; i++)
		if (strcmp(f->ch[i], name) == 0)
			return i;
	return -1;
}

static int fix_handler(void *user, const char *sec, const char *key, const char *val)
{
	struct h_fix *f = user;

	if (strcmp(sec, "fixture") == 0) {
		if (!strcmp(key, "output"))
			snprintf(f->output, sizeof(f->output), "%s", val);
		else if (!strcmp(key, "sample_rate"))
			f->rate = atof(val);
		else if (!strcmp(key, "noise_v"))
			f->noise_v = atof(val);
	} else if (strncmp(sec, "channel ", 8) == 0) {
		int i = h_fix_channel(f, sec + 8);

		if (i < 0) {
			i = f->nch++;
			snprintf(f->ch[i], sizeof(f->ch[i]), "%s", sec + 8);
		}
		if (!strcmp(key, "sensitivity_mv_n"))
			f->force[i] = 1;
		if (!strncmp(key, "sensitivity_mv_", 15))
			f->sens[i] = atof(val);
	} else if (strncmp(sec, "mode ", 5) == 0) {
		struct h_mode *m = f->nm ? &f->m[f->nm - 1] : NULL;
		int c;

		if (m == NULL || strcmp(m->id, sec + 5) != 0) {
			m = &f->m[f->nm++];
			snprintf(m->id, sizeof(m->id), "%s", sec + 5);
		}
		if (!strcmp(key, "frequency"))
			m->f = atof(val);
		else if (!strcmp(key, "damping"))
			m->zeta = atof(val);
		else if (!strcmp(key, "predicted"))
			snprintf(m->predicted, sizeof(m->predicted), "%s", val);
		else if (!strcmp(key, "offset_percent"))
			m->offset_percent = atof(val);
		else if (!strcmp(key, "visible")) {
			char buf[256], *tok, *save;

			snprintf(buf, sizeof(buf), "%s", val);
			for (tok = strtok_r(buf, " ,", &save); tok; tok = strtok_r(NULL, " ,", &save))
				if ((c = h_fix_channel(f, tok)) >= 0)
					m->visible[c] = 1;
		} else if ((c = h_fix_channel(f, key)) >= 0)
			m->res[c] = atof(val);
	} else if (strncmp(sec, "hit ", 4) == 0) {
		static char last[32];
		struct h_hit *h;

		if (f->nh == 0 || strcmp(last, sec + 4) != 0) {
			snprintf(last, sizeof(last), "%s", sec + 4);
			h = &f->h[f->nh++];
			h->width = 0.0002;
		}
		h = &f->h[f->nh - 1];
		if (!strcmp(key, "time"))
			h->t = atof(val);
		else if (!strcmp(key, "force"))
			h->force = atof(val);
		else if (!strcmp(key, "width"))
			h->width = atof(val);
		else if (!strcmp(key, "second_delay"))
			h->second_delay = atof(val);
		else if (!strcmp(key, "second_force"))
			h->second_force = atof(val);
		else if (!strcmp(key, "expect"))
			snprintf(h->expect, sizeof(h->expect), "%s", val);
	}
	return 1;
}

int h_fix_load(struct h_fix *f, const char *name)
{
	char path[1024];

	memset(f, 0, sizeof(*f));
	snprintf(path, sizeof(path), "%s/%s.fix", FIXTURE_DIR, name);
	if (ini_parse(path, fix_handler, f) != 0)
		fail_msg("cannot read fixture spec %s", path);
	return 0;
}

/* ---- a PostgreSQL server of the test's own (tools/pgserver.h) -------------- */

int h_pg_start(const char *dir, char *url, size_t len)
{
	char log[600];
	int rc = pgserver_start(dir, url, len);

	snprintf(log, sizeof(log), "%s/pg.log", dir);
	if (rc == -2)
		fail_msg("the PostgreSQL server did not start: %s", h_slurp(log));
	return rc;
}

int h_pg_resume(const char *dir)
{
	return pgserver_resume(dir);
}

void h_pg_stop(const char *dir)
{
	pgserver_stop(dir);
}

long long h_pg_int(const char *url, const char *sql)
{
	char out[600], *text, *argv[] = { "/usr/bin/psql", "-XAtq", "-d", (char *)url, "-c", (char *)sql, NULL };
	static int n;
	long long v;

	snprintf(out, sizeof(out), "/tmp/impactd-psql-%d-%d.out", (int)getpid(), n++);
	if (h_run(argv, out, NULL) != 0) {
		unlink(out);
		return -1;
	}
	text = h_slurp(out);
	unlink(out);
	v = text && text[0] ? strtoll(text, NULL, 10) : -1;
	free(text);
	return v;
}

long long h_sql_try(const char *db, const char *sql)
{
	sqlite3 *d;
	sqlite3_stmt *q;
	long long v = -1;

	if (sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL) == SQLITE_OK &&
	    sqlite3_busy_timeout(d, 5000) == SQLITE_OK && sqlite3_prepare_v2(d, sql, -1, &q, NULL) == SQLITE_OK) {
		if (sqlite3_step(q) == SQLITE_ROW)
			v = sqlite3_column_int64(q, 0);
		sqlite3_finalize(q);
	}
	sqlite3_close(d);
	return v;
}

