/*
 * test_web.c - the daemon's HTTP side, over real TCP: the readings are the
 * control socket's own replies; an action without the token gets 403, and
 * with it goes through the session logic; malformed, oversized and slow
 * requests do no harm; the event stream carries the session's hits as
 * they land; impactctl web prints the address with the token; a taken
 * port leaves the daemon serving its socket.
 */
#include "harness.h"

#include <arpa/inet.h>
#include <math.h>
#include <stdbool.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <sndfile.h>

static char sock[600], conf[600], errlog[600], url[256], token[80];
static int port, pid;

static int http_raw(const char *raw, size_t len, char **answer)
{
	return h_http_raw(port, raw, len, answer);
}

static int http(const char *method, const char *path, const char *tok, char **body)
{
	return h_http(port, method, path, tok, body);
}

static int ctl(char **out, char **err, char *const args[])
{
	return h_impactctl(sock, h_dir, out, err, args);
}

static int setup(void **state)
{
	char exe[512];
	char *argv[] = { exe, "--config", conf, "--socket", sock, NULL };
	FILE *f;

	h_dir_setup(state);
	snprintf(sock, sizeof(sock), "%s/d.sock", h_dir);
	snprintf(conf, sizeof(conf), "%s/d.conf", h_dir);
	snprintf(errlog, sizeof(errlog), "%s/d.err", h_dir);
	assert_non_null(f = fopen(conf, "w"));
	fprintf(f, "[acquisition]\nfile = %s/wheel_wear_0.flac\nsample_rate = 25600\n"
		"[channel radial]\nindex = 0\nsensitivity_mv_g = 10\n"
		"[channel axial]\nindex = 1\nsensitivity_mv_g = 10\n"
		"[trigger]\nchannel = radial\nlevel = 20\n[analysis]\nblock = 16384\n"
		"[daemon]\nhttp = 127.0.0.1:0\n[store]\ndb = %s/web.db\n", GEN_DIR, h_dir);
	fclose(f);
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	pid = h_spawn(argv, NULL, errlog, NULL);
	return h_web_address(sock, url, sizeof(url), token, sizeof(token), &port);
}

static int teardown(void **state)
{
	h_kill(pid);
	return h_dir_teardown(state);
}

/* A reading is the socket's own reply; impactctl web names the address and the token. */
static void test_readings_and_address(void **s)
{
	char *body, *out, *err, want[400];

	(void)s;
	assert_int_equal(http("GET", "/api/status", NULL, &body), 200);
	assert_int_equal(ctl(&out, &err, (char *[]){ "status", "--json", NULL }), 0);
	assert_string_equal(body, out);		/* the same handler, the same bytes */
	free(body), free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "web", NULL }), 0);
	snprintf(want, sizeof(want), "%s?token=%s\n", url, token);
	assert_string_equal(out, want);
	free(out), free(err);
	assert_int_equal(http("GET", "/api/nothing", NULL, &body), 404);
	free(body);
	assert_int_equal(http("GET", "/api/accept?index=1", token, &body), 405);
	free(body);
	assert_int_equal(http("GET", "/", NULL, &body), 404);	/* no page installed: said */
	assert_non_null(strstr(body, "the page is not installed here"));
	free(body);
	assert_int_equal(http("GET", "/../d.conf", NULL, &body), 404);
	free(body);
}

/* Every action needs the token: without it, or with another, 403; with it, the session logic. */
static void test_actions_need_the_token(void **s)
{
	static const char *const paths[] = { "/api/accept?index=1", "/api/reject?index=2" };
	char *body, wrong[80];

	(void)s;
	snprintf(wrong, sizeof(wrong), "%s", token);
	wrong[0] = wrong[0] == 'a' ? 'b' : 'a';
	for (size_t i = 0; i < 2; i++) {
		assert_int_equal(http("POST", paths[i], NULL, &body), 403);
		assert_non_null(strstr(body, "an action needs the token"));
		free(body);
		assert_int_equal(http("POST", paths[i], wrong, &body), 403);
		free(body);
		assert_int_equal(http("POST", paths[i], token, &body), 409);
		assert_non_null(strstr(body, "no session is running"));
		free(body);
	}
	assert_int_equal(http("POST", "/api/reject?index=0", token, &body), 400);
	free(body);
}

/*
 * A header without its colon, a binary method, a 64 KiB header, an unknown
 * HTTP version, a line with no path (libmicrohttpd closes it unanswered)
 * and a request that never ends: refused, and others still served.
 */
static void test_bad_requests_do_no_harm(void **s)
{
	static char big[70000];
	static const char no_colon[] = "GET /api/status HTTP/1.1\r\nHost x\r\n\r\n";
	static const char binary[] = "\x00\x01 /api/status HTTP/1.1\r\nHost: x\r\n\r\n";
	static const char version[] = "GET /api/status HTTP/9.9\r\nHost: x\r\n\r\n";
	char *answer, *body;
	int slow, n;

	(void)s;
	assert_int_equal(http_raw(no_colon, sizeof(no_colon) - 1, &answer), 400);
	free(answer);
	assert_int_equal(http_raw(binary, sizeof(binary) - 1, &answer), 400);
	free(answer);
	assert_int_equal(http_raw(version, sizeof(version) - 1, &answer), 505);
	free(answer);
	assert_int_equal(http_raw("GARBAGE\r\n\r\n", 11, &answer), 0);	/* closed */
	free(answer);
	n = snprintf(big, sizeof(big), "GET /api/status HTTP/1.1\r\nHost: x\r\nX-Big: ");
	memset(big + n, 'a', 65536);
	memcpy(big + n + 65536, "\r\n\r\n", 5);
	assert_true(http_raw(big, strlen(big), &answer) >= 400);
	free(answer);
	slow = h_http_connect(port);		/* half a request line, then nothing */
	assert_true(write(slow, "GET /api/sta", 12) == 12);
	assert_int_equal(http("GET", "/api/status", NULL, &body), 200);
	free(body);
	close(slow);
}

/* The event stream: a session's hits arrive as "data:" lines; a hit read back over HTTP. */
static void test_event_stream(void **s)
{
	char req[256], buf[8192], *out, *err, *body;
	size_t n = 0;
	int fd = h_http_connect(port), hits = 0;
	time_t until = time(NULL) + 30;

	(void)s;
	snprintf(req, sizeof(req), "GET /api/events HTTP/1.1\r\nHost: x\r\n\r\n");
	assert_true(write(fd, req, strlen(req)) == (ssize_t)strlen(req));
	usleep(200000);		/* the stream is open before the session starts */
	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", "W-WEB", NULL }), 0);
	free(out), free(err);
	while (hits < 2 && time(NULL) < until) {
		struct pollfd p = { .fd = fd, .events = POLLIN };
		ssize_t r;

		if (poll(&p, 1, 1000) != 1)
			continue;
		if ((r = read(fd, buf + n, sizeof(buf) - n - 1)) <= 0)
			break;
		n += (size_t)r;
		buf[n] = '\0';
		hits = 0;
		for (const char *q = buf; (q = strstr(q, "data: {\"v\":1,\"event\":\"hit\"")) != NULL; q++)
			hits++;
	}
	close(fd);
	assert_non_null(strstr(buf, "HTTP/1.1 200"));
	assert_non_null(strstr(buf, "Content-Type: text/event-stream"));
	assert_true(hits >= 2);
	assert_int_equal(http("GET", "/api/hit?index=1", NULL, &body), 200);
	assert_non_null(strstr(body, "\"ok\":true,\"index\":1,\"verdict\":"));
	assert_non_null(strstr(body, "\"channels\":[{\"name\":\"radial\""));
	/* no hammer: no FRF, no band; the average's peaks at the fixture's modes */
	assert_null(strstr(body, "\"h1\":"));
	assert_non_null(strstr(body, "\"usable_band_hz\":null"));
	{
		struct h_fix fx;
		const char *radial = strstr(body, "{\"name\":\"radial\""), *axial = strstr(body, "{\"name\":\"axial\"");

		h_fix_load(&fx, "wheel_wear_0");
		for (int m = 0; m < fx.nm; m++) {
			bool found = false;

			if (!fx.m[m].visible[0])
				continue;
			static const char key[] = "\"kind\":\"peak\",\"frequency_hz\":";

			for (const char *q = radial; (q = strstr(q, key)) && q < axial; q++)
				found |= fabs(strtod(q + strlen(key), NULL) - fx.m[m].f) < 0.005 * fx.m[m].f;
			if (!found)
				fail_msg("no radial peak of the average at %s, %.1f Hz", fx.m[m].id, fx.m[m].f);
		}
	}
	free(body);
	assert_int_equal(http("GET", "/api/level", NULL, &body), 200);
	assert_non_null(strstr(body, "\"trigger\":{\"channel\":\"radial\""));
	free(body);
	assert_int_equal(ctl(&out, &err, (char *[]){ "abort", NULL }), 0);
	free(out), free(err);
}

/* n numbers of the JSON array after key (at or after from) into v; the count read. */
static size_t json_array(const char *from, const char *key, double *v, size_t n)
{
	const char *q = strstr(from, key);
	size_t k = 0;
	char *end;

	if (q == NULL)
		return 0;
	for (q += strlen(key); k < n && *q != ']'; q = end + (*end == ',')) {
		v[k] = strtod(q, &end);
		if (end == q)
			break;
		k++;
	}
	return k;
}

/*
 * While idle the level is pushed 10 times a second, and it is the
 * recording itself: its 100 buckets are the minimum and maximum of 100
 * consecutive 10 ms slices of the file, as libsndfile reads it and the
 * configuration scales it (range 5 V, 10 mV/g).
 */
static void test_idle_level(void **s)
{
	char req[128], *buf = malloc(1 << 20), path[600];
	size_t n = 0, frames;
	int fd = h_http_connect(port), events = 0;
	struct timespec t0, t;
	double lo[100], hi[100], scale = 5.0 / (10e-3 / 9.80665);
	const char *last = "";
	float *x;
	SF_INFO info = { 0 };
	SNDFILE *sf;
	bool found = false;

	(void)s;
	assert_non_null(buf);
	snprintf(req, sizeof(req), "GET /api/level/events HTTP/1.1\r\nHost: x\r\n\r\n");
	assert_true(write(fd, req, strlen(req)) == (ssize_t)strlen(req));
	clock_gettime(CLOCK_MONOTONIC, &t0);
	do {			/* 2.5 s of the stream */
		struct pollfd p = { .fd = fd, .events = POLLIN };
		ssize_t r;

		if (poll(&p, 1, 100) == 1 && (r = read(fd, buf + n, (1 << 20) - n - 1)) > 0)
			n += (size_t)r;
		clock_gettime(CLOCK_MONOTONIC, &t);
	} while (t.tv_sec - t0.tv_sec + 1e-9 * (double)(t.tv_nsec - t0.tv_nsec) < 2.5);
	close(fd);
	buf[n] = '\0';
	assert_non_null(strstr(buf, "Content-Type: text/event-stream"));
	for (const char *q = buf; (q = strstr(q, "data: {\"v\":1,\"ok\":true,\"source\":\"idle\"")); q++)
		events++, last = q;
	if (events < 13)	/* >= 5 a second, with the device's opening */
		fail_msg("%d level events in 2.5 s: %.300s", events, buf);
	assert_non_null(strstr(last, "\"points\":100,"));
	assert_non_null(strstr(last, "\"trigger\":{\"channel\":\"radial\",\"level\":20}"));
	assert_int_equal(json_array(last, "\"min\":[", lo, 100), 100);
	assert_int_equal(json_array(last, "\"max\":[", hi, 100), 100);

	snprintf(path, sizeof(path), "%s/wheel_wear_0.flac", GEN_DIR);
	assert_non_null(sf = sf_open(path, SFM_READ, &info));
	frames = (size_t)info.frames;
	assert_non_null(x = malloc(frames * 2 * sizeof(float)));
	assert_int_equal(sf_readf_float(sf, x, info.frames), info.frames);
	sf_close(sf);
	/* the buckets of 256 frames (25.6 kHz / 100) start at a multiple of 256, the file looping */
	for (size_t o = 0; o < frames && !found; o += 256) {
		found = true;
		for (size_t b = 0; b < 100 && found; b++) {
			double mn = 1e30, mx = -1e30;

			for (size_t k = 0; k < 256; k++) {
				double v = scale * x[2 * ((o + 256 * b + k) % frames)];

				mn = v < mn ? v : mn;
				mx = v > mx ? v : mx;
			}
			found = fabs(mn - lo[b]) <= 1e-4 * fabs(mn) + 1e-3 &&
				fabs(mx - hi[b]) <= 1e-4 * fabs(mx) + 1e-3;
		}
	}
	free(x);
	free(buf);
	assert_true(found);
}

/* A second daemon on the same port: it says so, and serves its socket all the same. */
static void test_taken_port(void **s)
{
	char exe[512], c2[700], s2[700], e2[700], *out, *err, *text;
	char *argv[] = { exe, "--config", c2, "--socket", s2, NULL };
	FILE *f;
	int p2, rc = 1;

	(void)s;
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(c2, sizeof(c2), "%s/d2.conf", h_dir);
	snprintf(s2, sizeof(s2), "%s/d2.sock", h_dir);
	snprintf(e2, sizeof(e2), "%s/d2.err", h_dir);
	assert_non_null(f = fopen(c2, "w"));
	fprintf(f, "[daemon]\nhttp = 127.0.0.1:%d\n", port);
	fclose(f);
	p2 = h_spawn(argv, NULL, e2, NULL);
	for (int i = 0; i < 100 && rc != 0; i++) {
		usleep(50000);
		rc = h_impactctl(s2, h_dir, &out, &err, (char *[]){ "status", NULL });
		free(out), free(err);
	}
	assert_int_equal(rc, 0);
	h_kill(p2);
	text = h_slurp(e2);
	assert_non_null(strstr(text, "cannot listen there"));
	free(text);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_readings_and_address),
		cmocka_unit_test(test_actions_need_the_token),
		cmocka_unit_test(test_bad_requests_do_no_harm),
		cmocka_unit_test(test_idle_level),
		cmocka_unit_test(test_event_stream),
		cmocka_unit_test(test_taken_port),
	};

	signal(SIGPIPE, SIG_IGN);
	return cmocka_run_group_tests_name("web", tests, setup, teardown);
}
