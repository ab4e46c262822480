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
	free(body);
	assert_int_equal(http("GET", "/api/level", NULL, &body), 200);
	assert_non_null(strstr(body, "\"trigger\":{\"channel\":\"radial\""));
	free(body);
	assert_int_equal(ctl(&out, &err, (char *[]){ "abort", NULL }), 0);
	free(out), free(err);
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
		cmocka_unit_test(test_event_stream),
		cmocka_unit_test(test_taken_port),
	};

	signal(SIGPIPE, SIG_IGN);
	return cmocka_run_group_tests_name("web", tests, setup, teardown);
}
