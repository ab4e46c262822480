/*
 * cli_session.c - the session commands (see cli_session.h).
 */
#include "cli_session.h"
#include "ctlsock.h"
#include "ctlclient.h"
#include "text.h"
#include "log.h"

#include <errno.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define LINE_MAX_REPLY (CTLSOCK_MAX_REPLY + 2)	/* a hit's view is the longest reply */

enum { OPT_WHEEL = 256, OPT_OPERATOR, OPT_NOTES, OPT_AVERAGES, OPT_SETTING };

/* status for people: one line for the state and the session, one for the last hit */
static void print_status(const char *line)
{
	char state[32], wheel[256], acc[16], rej[16], target[16], t[32], st[32], reason[32], run[24];

	ctlclient_field(line, "state", state, sizeof(state));
	ctlclient_field(line, "wheel", wheel, sizeof(wheel));
	ctlclient_field(line, "accepted", acc, sizeof(acc));
	ctlclient_field(line, "rejected", rej, sizeof(rej));
	ctlclient_field(line, "target", target, sizeof(target));
	ctlclient_field(line, "last_run", run, sizeof(run));
	if (strcmp(state, "idle") == 0)
		printf("idle%s%s\n", strcmp(run, "0") != 0 ? "; last stored run " : "",
		       strcmp(run, "0") != 0 ? run : "");
	else
		printf("%s: wheel %s, %s/%s accepted, %s rejected\n", state, wheel, acc,
		       strcmp(target, "0") == 0 ? "all" : target, rej);
	if (ctlclient_field(line, "time_s", t, sizeof(t))[0]) {
		ctlclient_field(line, "status", st, sizeof(st));
		ctlclient_field(line, "reason", reason, sizeof(reason));
		printf("last hit at %.4f s: %s%s%s%s\n", atof(t), st, strcmp(reason, "null") ? " (" : "",
		       strcmp(reason, "null") ? reason : "", strcmp(reason, "null") ? ")" : "");
	}
	ctlclient_field(line, "gaps", t, sizeof(t));
	ctlclient_field(line, "overruns", st, sizeof(st));
	if (strcmp(state, "idle") != 0 && (atoi(t) > 0 || atoi(st) > 0))
		printf("stream: %s gap%s, %s overrun%s\n", t, strcmp(t, "1") ? "s" : "", st,
		       strcmp(st, "1") ? "s" : "");
}

/* " (reason)" for a reason that is not null, else "" (in buf [size: len]) */
static const char *paren(const char *reason, char *buf, size_t len)
{
	if (strcmp(reason, "null") == 0 || reason[0] == '\0')
		buf[0] = '\0';
	else
		snprintf(buf, len, " (%s)", reason);
	return buf;
}

/* "; N/TARGET accepted [####....]" or "; N accepted" */
static void print_progress(const char *line)
{
	char acc[16], target[16], bar[21];
	int a = atoi(ctlclient_field(line, "accepted", acc, sizeof(acc)));
	int n = atoi(ctlclient_field(line, "target", target, sizeof(target)));
	int fill;

	if (n <= 0) {
		printf("; %d accepted\n", a);
		return;
	}
	fill = a >= n ? 20 : 20 * a / n;
	memset(bar, '#', (size_t)fill);
	memset(bar + fill, '.', (size_t)(20 - fill));
	bar[20] = '\0';
	printf("; %d/%d accepted [%s]\n", a, n, bar);
}

/* a watch line for people: a hit with the progress to the target, or how the session ended */
static void print_event(const char *line)
{
	char ev[16], idx[16], t[32], st[32], reason[32], run[24], p[48];

	ctlclient_field(line, "event", ev, sizeof(ev));
	ctlclient_field(line, "index", idx, sizeof(idx));
	ctlclient_field(line, "status", st, sizeof(st));
	if (strcmp(ev, "hit") == 0) {
		ctlclient_field(line, "time_s", t, sizeof(t));
		ctlclient_field(line, "reason", reason, sizeof(reason));
		printf("hit %s at %.4f s: %s%s", idx, atof(t), st, paren(reason, p, sizeof(p)));
		print_progress(line);
	} else if (strcmp(ev, "override") == 0) {
		ctlclient_field(line, "overrode", reason, sizeof(reason));
		if (strcmp(reason, "null") != 0)
			printf("hit %s %s by the operator (was %s)", idx, st, reason);
		else
			printf("hit %s %s by the operator (its automatic verdict again)", idx, st);
		print_progress(line);
	} else if (strcmp(ev, "stored") == 0) {
		char rec[1024];

		ctlclient_field(line, "recording", rec, sizeof(rec));
		printf("session stored as run %s%s%s%s\n",
		       ctlclient_field(line, "run_id", run, sizeof(run)), rec[0] ? " (recording " : "",
		       rec, rec[0] ? ")" : "");
	} else if (strcmp(ev, "discarded") == 0) {
		puts("session discarded");
	} else if (strcmp(ev, "device") == 0) {
		char why[600];

		ctlclient_field(line, "state", st, sizeof(st));
		ctlclient_field(line, "message", why, sizeof(why));
		puts(strcmp(st, "device_lost") == 0 ? "device lost: reconnecting (hits across the gap "
		     "are rejected)" : strcmp(st, "device_incompatible") == 0 ? "device incompatible: "
		     "it answers but does not fit the configuration; retrying" : "device back: armed");
		if (why[0])
			printf("  %s\n", why);
	} else if (ev[0]) {
		printf("session %s: %s\n", ev, ctlclient_field(line, "error", reason, sizeof(reason)));
	}
}

/*
 * Send one request to the daemon and print its reply (and, for watch,
 * every line after it until the daemon closes). Exit status: 0 when the
 * reply says "ok":true, 1 otherwise.
 */
static int control(const struct cli_ctx *ctx, const char *cmd, const struct ctlclient_field *f,
		   size_t n, bool json)
{
	static char line[LINE_MAX_REPLY];
	struct ctlclient *c;
	bool watch = strcmp(cmd, "watch") == 0;
	int rc;

	if (ctx->socket == NULL) {
		log_err("%s: --socket PATH is required (impactctl --socket PATH %s)", cmd, cmd);
		return 2;
	}
	if ((rc = ctlclient_open(&c, ctx->socket)) < 0) {
		if (ctx->socket_default)
			log_err("(%s: [daemon] socket of %s; --socket PATH for another)", ctx->socket, ctx->from);
		return rc == -ENAMETOOLONG ? 2 : 1;
	}
	if ((rc = ctlclient_send(c, cmd, f, n)) < 0 || ctlclient_read(c, line, sizeof(line)) < 0) {
		if (rc == 0)
			log_err("%s: the daemon closed the connection", ctx->socket);
		ctlclient_close(c);
		return rc == -E2BIG ? 2 : 1;
	}
	if (!ctlclient_ok(line)) {	/* the daemon's message; the reply itself with --json */
		char why[LOG_ERROR_MAX + 256];

		if (json)
			puts(line);
		else
			log_err("%s: %s", cmd, ctlclient_field(line, "error", why, sizeof(why)));
		ctlclient_close(c);
		return 1;
	}
	if (strcmp(cmd, "status") == 0 && !json)
		print_status(line);
	else if (!watch || json)
		puts(line);
	else
		printf("watching %s\n", ctx->socket);
	fflush(stdout);
	while (watch && ctlclient_read(c, line, sizeof(line)) == 0) {
		if (json)
			puts(line);
		else
			print_event(line);
		fflush(stdout);
	}
	ctlclient_close(c);
	if (watch) {		/* it only ends when the daemon does */
		log_err("watch: %s: the daemon went away (stopped, or restarted)", ctx->socket);
		return 1;
	}
	return 0;
}

/* A command with no option but --json and no argument. */
static int simple(const struct cli_ctx *ctx, int argc, char **argv, const struct cli_cmd *cmd)
{
	static const struct option opts[] = { CLI_OPT_JSON, { 0 } };
	struct cli_args a;
	int opt;

	cli_args_init(&a, cmd, argc, argv);
	if ((opt = cli_getopt(&a, "", opts)) != 0 || cli_positionals(&a, 0, "") < 0)
		return 2;
	return control(ctx, cmd->name, NULL, 0, a.fmt == REPORT_JSON);
}

/* accept N, reject N: any hit of the session, by its index. */
static int by_index(const struct cli_ctx *ctx, int argc, char **argv, const struct cli_cmd *cmd)
{
	static const struct option opts[] = { CLI_OPT_JSON, { 0 } };
	struct ctlclient_field f;
	struct cli_args a;
	char *end;
	long idx;

	cli_args_init(&a, cmd, argc, argv);
	if (cli_getopt(&a, "", opts) != 0 || cli_positionals(&a, 1, "a hit's index") < 0)
		return 2;
	errno = 0;
	idx = strtol(a.argv[a.next], &end, 10);
	if (errno || end == a.argv[a.next] || *end || idx < 1 || idx > 1000000000) {
		log_err("%s: '%s' is not a hit's index (1, 2, ...)", cmd->name, a.argv[a.next]);
		return 2;
	}
	f = (struct ctlclient_field){ "index", NULL, idx, 0 };
	return control(ctx, cmd->name, &f, 1, a.fmt == REPORT_JSON);
}

/* web: the page's address with the actions' token, from the file the daemon wrote. */
static int cmd_web(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = { { 0 } };
	char path[1100], url[256], token[80];
	struct cli_args a;
	FILE *f;

	cli_args_init(&a, &cli_session_cmds[11], argc, argv);
	if (cli_getopt(&a, "", opts) != 0 || cli_positionals(&a, 0, "") < 0)
		return 2;
	if (ctx->socket == NULL) {
		log_err("web: --socket PATH is required (impactctl --socket PATH web)");
		return 2;
	}
	snprintf(path, sizeof(path), "%s.web", ctx->socket);
	if ((f = fopen(path, "r")) == NULL) {
		log_err("%s: %s: the daemon serves no page ([daemon] http = off, or it is not running)",
			path, strerror(errno));
		return 1;
	}
	if (!fgets(url, sizeof(url), f) || !fgets(token, sizeof(token), f)) {
		fclose(f);
		log_err("%s: not the page's address and token", path);
		return 1;
	}
	fclose(f);
	url[strcspn(url, "\n")] = '\0';
	token[strcspn(token, "\n")] = '\0';
	printf("%s?token=%s\n", url, token);
	return 0;
}

static int cmd_start(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		{ "wheel", required_argument, NULL, OPT_WHEEL },
		{ "operator", required_argument, NULL, OPT_OPERATOR },
		{ "notes", required_argument, NULL, OPT_NOTES },
		{ "averages", required_argument, NULL, OPT_AVERAGES },
		{ "trigger-channel", required_argument, NULL, OPT_SETTING + 0 },
		{ "trigger-level", required_argument, NULL, OPT_SETTING + 1 },
		{ "pretrigger", required_argument, NULL, OPT_SETTING + 2 },
		{ "window", required_argument, NULL, OPT_SETTING + 3 },
		{ "block", required_argument, NULL, OPT_SETTING + 4 },
		CLI_OPT_JSON, { 0 }
	};
	const char *wheel = NULL, *oper = NULL, *notes = NULL, *set[CTL_SETTINGS] = { 0 };
	struct ctlclient_field f[4 + CTL_SETTINGS];
	struct cli_args a;
	double avg = -1;
	size_t n = 0;
	int opt;

	cli_args_init(&a, &cli_session_cmds[0], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0) {
		switch (opt) {
		case OPT_WHEEL: wheel = optarg; break;
		case OPT_OPERATOR: oper = optarg; break;
		case OPT_NOTES: notes = optarg; break;
		case OPT_SETTING + 0: case OPT_SETTING + 1: case OPT_SETTING + 2:
		case OPT_SETTING + 3: case OPT_SETTING + 4:
			set[opt - OPT_SETTING] = optarg;	/* the daemon's configuration checks it */
			break;
		case OPT_AVERAGES:
			if (cli_parse_num("--averages", optarg, &avg) < 0 || avg != floor(avg) ||
			    avg < 0 || avg > 100000) {
				log_err("--averages %s: must be a whole number from 0 to 100000", optarg);
				return 2;
			}
			break;
		}
	}
	if (opt < 0 || cli_positionals(&a, 0, "") < 0)
		return 2;
	if (wheel == NULL) {
		log_err("start needs --wheel ID");
		return 2;
	}
	{
		const char *names[] = { "--wheel", "--operator", "--notes" }, *vals[] = { wheel, oper, notes };
		size_t max[] = { TEXT_WHEEL_MAX, TEXT_NOTE_MAX, TEXT_NOTE_MAX };
		char why[96];

		for (int i = 0; i < 3; i++)
			if (vals[i] && text_check(vals[i], max[i], why, sizeof(why)) < 0) {
				log_err("%s: %s", names[i], why);
				return 2;
			}
	}
	f[n++] = (struct ctlclient_field){ "wheel", wheel, 0, 0 };
	if (oper)
		f[n++] = (struct ctlclient_field){ "operator", oper, 0, 0 };
	if (notes)
		f[n++] = (struct ctlclient_field){ "notes", notes, 0, 0 };
	if (avg >= 0)
		f[n++] = (struct ctlclient_field){ "averages", NULL, (long)avg, 0 };
	for (int i = 0; i < CTL_SETTINGS; i++)
		if (set[i])
			f[n++] = (struct ctlclient_field){ ctl_setting_key[i], set[i], 0, 0 };
	return control(ctx, "start", f, n, a.fmt == REPORT_JSON);
}

#define SIMPLE(fn, i) \
	static int fn(const struct cli_ctx *ctx, int argc, char **argv) \
	{ return simple(ctx, argc, argv, &cli_session_cmds[i]); }
SIMPLE(cmd_status, 1)
SIMPLE(cmd_watch, 2)
SIMPLE(cmd_abort, 4)
SIMPLE(cmd_accept_last, 5)
SIMPLE(cmd_reject_last, 6)
SIMPLE(cmd_level, 10)

/* stop [--force]: without an accepted hit, only --force stores the session. */
static int cmd_stop(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = { { "force", no_argument, NULL, 'f' }, CLI_OPT_JSON, { 0 } };
	struct ctlclient_field f = { "force", NULL, 1, 1 };
	struct cli_args a;
	bool force = false;
	int opt;

	cli_args_init(&a, &cli_session_cmds[3], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0)
		force |= opt == 'f';
	if (opt < 0 || cli_positionals(&a, 0, "") < 0)
		return 2;
	return control(ctx, "stop", force ? &f : NULL, force ? 1 : 0, a.fmt == REPORT_JSON);
}

static int cmd_accept(const struct cli_ctx *ctx, int argc, char **argv)
{
	return by_index(ctx, argc, argv, &cli_session_cmds[7]);
}

static int cmd_reject(const struct cli_ctx *ctx, int argc, char **argv)
{
	return by_index(ctx, argc, argv, &cli_session_cmds[8]);
}

static int cmd_hit(const struct cli_ctx *ctx, int argc, char **argv)
{
	return by_index(ctx, argc, argv, &cli_session_cmds[9]);
}

const struct cli_cmd cli_session_cmds[] = {
	{ "start", "--wheel ID [--operator NAME] [--averages N] [--notes TEXT] [--trigger-channel NAME]"
	  " [--trigger-level X] [--pretrigger S] [--window rect|exponential] [--block N] [--json]",
	  "start a measurement session with these settings, stored with its run (the reply is the "
	  "daemon's JSON line)", cmd_start },
	{ "status", "[--json]", "the daemon's state, the session's progress and its last hit",
	  cmd_status },
	{ "watch", "[--json]", "a line per hit, override and device change, until the daemon closes",
	  cmd_watch },
	{ "stop", "[--force] [--json]", "end the session now and store it (one without an accepted hit "
	  "only with --force: abort discards it)", cmd_stop },
	{ "abort", "[--json]", "end the session now and discard it", cmd_abort },
	{ "accept-last", "[--json]", "accept the last hit (not a truncated or data_gap record)",
	  cmd_accept_last },
	{ "reject-last", "[--json]", "reject the last hit; its spectra are taken out exactly",
	  cmd_reject_last },
	{ "accept", "N [--json]", "accept hit N of the session (the averages computed again from "
	  "the kept records)", cmd_accept },
	{ "reject", "N [--json]", "reject hit N of the session (the averages computed again from "
	  "the kept records)", cmd_reject },
	{ "hit", "N", "hit N of the session for a screen, as the daemon's JSON line: every channel's "
	  "signal (min and max per bucket), its spectrum and the running average's", cmd_hit },
	{ "level", "", "the last second of every channel (the session's, or idle the device's), as "
	  "the daemon's JSON line: 100 buckets of min and max, its peak against full scale, the "
	  "trigger", cmd_level },
	{ "web", "", "the daemon's page: its address, with the token its actions need", cmd_web },
	{ NULL, NULL, NULL, NULL }
};

int cli_session_forward(const struct cli_ctx *ctx, int argc, char **argv)
{
	if (argc > 1) {
		log_err("unexpected argument '%s'", argv[1]);
		return 2;
	}
	return control(ctx, argv[0], NULL, 0, false);
}
