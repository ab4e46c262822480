/*
 * impactctl.c - query stored runs: runs, impacts, peaks, spectra.
 *
 * Opens the database read-only (it works while impactd writes, under WAL)
 * and prints through report.c. Exit status: 0, 1 when the query failed
 * (no such run, channel or quantity; a foreign file), 2 for bad usage.
 */
#include "cfg.h"
#include "ctlproto.h"
#include "export.h"
#include "history.h"
#include "json.h"
#include "plot.h"
#include "reprocess.h"
#include "log.h"
#include "version.h"
#include "model.h"
#include "report.h"
#include "store.h"

#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

static void usage(FILE *f)
{
	fputs("usage: impactctl --db F runs [--wheel ID] [--since DATE] [--until DATE]\n"
	      "                 [--source TEXT] [--json|--csv]\n"
	      "       impactctl --db F show RUN [--json]\n"
	      "       impactctl --db F diff RUN_A RUN_B [--tolerance PCT] [--json|--csv]\n"
	      "       impactctl --db F trend --wheel ID [--channel NAME] [--near HZ]\n"
	      "                 [--tolerance PCT] [--json|--csv]\n"
	      "       impactctl --db F impacts RUN [--json|--csv]\n"
	      "       impactctl --db F peaks RUN [--json|--csv]\n"
	      "       impactctl --db F spectrum RUN --channel NAME [--quantity Q]\n"
	      "                 [--band LO:HI] [--csv|--json]\n"
	      "       impactctl --db F compare RUN [--tolerance PCT] [--json]\n"
	      "       impactctl --db F export RUN --format uff58|csv|json -o FILE\n"
	      "       impactctl --db F reprocess RUN [--set SECTION.KEY=VALUE]... [--json]\n"
	      "       impactctl --db F plot RUN [--channel NAME] [--quantity Q] [--log] -o FILE.png|.svg\n"
	      "       impactctl model [--config F] [--json|--csv]\n"
	      "       impactctl model --receptance radial|axial [--theta DEG] [--band LO:HI]\n"
	      "                 [--step HZ] [--csv|--json]\n"
	      "       impactctl model --sweep KEY=LO:HI:STEP [--json|--csv]\n"
	      "       impactctl model --receptance radial|axial | --sweep KEY=LO:HI:STEP\n"
	      "                 --plot FILE.png|.svg      (paper Figs. 8, 11, 5, 6)\n"
	      "       impactctl --socket P status|watch|stop|abort|accept-last|reject-last\n"
	      "       impactctl --socket P start --wheel ID [--operator NAME] [--averages N]\n"
	      "                 [--notes TEXT]            (replies: JSON lines; status and\n"
	      "                                            watch: for people, JSON with --json)\n"
	      "       impactctl --version\n"
	      "quantities: acceleration_spectrum, accelerance_h1, accelerance_h2,\n"
	      "            receptance_h1, force_spectrum\n", f);
}

static int parse_run(const char *s, int64_t *out)
{
	char *end;
	long long v;

	errno = 0;
	v = strtoll(s, &end, 10);
	if (errno || end == s || *end || v <= 0) {
		log_err("'%s' is not a run id (a positive whole number)", s);
		return -EINVAL;
	}
	*out = v;
	return 0;
}

/* A finite number from the whole of s, or an error naming the option. */
static int parse_num(const char *opt, const char *s, double *v)
{
	char *end;

	*v = strtod(s, &end);
	if (end == s || *end || !isfinite(*v)) {
		log_err("%s %s: not a number", opt, s);
		return -EINVAL;
	}
	return 0;
}

/*
 * YYYY-MM-DD or YYYY-MM-DDTHH:MM:SSZ, into a started_at bound: a bare date
 * is the start of that day (since) or its end (until).
 */
static int parse_date(const char *opt, const char *s, int end_of_day, char *out, size_t len)
{
	int y, mo, d, h = 0, mi = 0, se = 0, n = 0;
	size_t l = strlen(s);

	if (l == 10 && sscanf(s, "%4d-%2d-%2d%n", &y, &mo, &d, &n) == 3 && n == 10) {
		if (end_of_day)
			h = 23, mi = 59, se = 59;
	} else if (!(l == 20 && sscanf(s, "%4d-%2d-%2dT%2d:%2d:%2dZ%n", &y, &mo, &d, &h, &mi, &se, &n) == 6 &&
		     n == 20)) {
		log_err("%s %s: expected YYYY-MM-DD or YYYY-MM-DDTHH:MM:SSZ (UTC)", opt, s);
		return -EINVAL;
	}
	if (mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || se > 60) {
		log_err("%s %s: not a valid date", opt, s);
		return -EINVAL;
	}
	if (y < 0 || y > 9999 || len < 21)
		return -EINVAL;
	snprintf(out, len, "%04d-%02d-%02dT%02d:%02d:%02dZ", y % 10000, mo % 100, d % 100, h % 100,
		 mi % 100, se % 100);
	return 0;
}

/* KEY=LO:HI:STEP */
static int parse_sweep(const char *s, char *key, size_t len, double *lo, double *hi, double *step)
{
	const char *eq = strchr(s, '=');
	char *end;

	if (eq == NULL || (size_t)(eq - s) >= len || eq == s)
		goto bad;
	memcpy(key, s, (size_t)(eq - s));
	key[eq - s] = '\0';
	*lo = strtod(eq + 1, &end);
	if (end == eq + 1 || *end != ':')
		goto bad;
	*hi = strtod(end + 1, &end);
	if (*end != ':')
		goto bad;
	*step = strtod(end + 1, &end);
	if (*end || !(*step > 0) || !(*hi >= *lo) || (*hi - *lo) / *step > 100000)
		goto bad;
	return 0;
bad:
	log_err("--sweep %s: expected KEY=LO:HI:STEP with LO <= HI and STEP > 0 "
		"(at most 100000 steps)", s);
	return -EINVAL;
}

static int parse_band(const char *s, double *lo, double *hi)
{
	char *end;

	*lo = strtod(s, &end);
	if (end == s || *end != ':')
		goto bad;
	s = end + 1;
	*hi = strtod(s, &end);
	if (end == s || *end || !isfinite(*lo) || !isfinite(*hi) || *lo < 0 || *hi <= *lo)
		goto bad;
	return 0;
bad:
	log_err("--band %s: expected LO:HI in Hz with 0 <= LO < HI", s);
	return -EINVAL;
}

/*
 * Analyse the stored records of run again, with the run's own configuration
 * and the overrides sets, and store a new run linked to it.
 */
static int reprocess(const char *db, int64_t run, const char *const *sets, size_t nsets,
		     enum report_fmt fmt)
{
	static struct cfg parent_cfg, cfg;
	static char text[16384];
	struct store *st;
	int64_t id = 0;
	int rc;

	if (store_open(&st, db, STORE_RW) < 0)
		return 1;
	rc = store_get_config(st, run, text, sizeof(text));
	if (rc == -ENOENT)
		log_err("no run %lld in the database", (long long)run);
	if (rc < 0 || cfg_load_text(&parent_cfg, text, "the run's configuration") < 0) {
		store_close(st);
		return 1;
	}
	cfg = parent_cfg;
	for (size_t i = 0; i < nsets; i++)
		if (cfg_set(&cfg, sets[i]) < 0) {
			store_close(st);
			return 2;
		}
	rc = reprocess_run(st, run, &cfg, &parent_cfg, &id);
	if (rc == 0)
		rc = report_summary(st, id, fmt == REPORT_JSON ? REPORT_JSON : REPORT_TABLE, stdout);
	store_close(st);
	return rc == -EINVAL ? 2 : rc < 0 ? 1 : 0;
}

/* one reply line from fd into buf [size: len], newline removed; 0, or -EPIPE at EOF */
static int read_line(int fd, char *buf, size_t len)
{
	size_t n = 0;

	for (;;) {
		char ch;
		ssize_t r = read(fd, &ch, 1);

		if (r < 0 && errno == EINTR)
			continue;
		if (r <= 0)
			return -EPIPE;
		if (ch == '\n')
			break;
		if (n + 1 < len)
			buf[n++] = ch;
	}
	buf[n] = '\0';
	return 0;
}

/*
 * The value of "key" in a reply line of the daemon's (which names each key
 * once): a string unquoted (simple escapes only), or the bare token
 * (number, true, false, null), into out [size: len]. "" when absent.
 */
static const char *reply_field(const char *line, const char *key, char *out, size_t len)
{
	char pat[64];
	const char *p;
	size_t n = 0;

	snprintf(pat, sizeof(pat), "\"%s\":", key);
	out[0] = '\0';
	if ((p = strstr(line, pat)) == NULL)
		return out;
	p += strlen(pat);
	if (*p == '"') {
		for (p++; *p && *p != '"' && n + 1 < len; p++)
			out[n++] = *p == '\\' && p[1] ? *++p : *p;
	} else {
		while (*p && !strchr(",}]", *p) && n + 1 < len)
			out[n++] = *p++;
	}
	out[n] = '\0';
	return out;
}

/* status for people: one line for the state and the session, one for the last hit */
static void print_status(const char *line)
{
	char state[32], wheel[256], acc[16], rej[16], target[16], t[32], st[16], reason[32], run[24];

	reply_field(line, "state", state, sizeof(state));
	reply_field(line, "wheel", wheel, sizeof(wheel));
	reply_field(line, "accepted", acc, sizeof(acc));
	reply_field(line, "rejected", rej, sizeof(rej));
	reply_field(line, "target", target, sizeof(target));
	reply_field(line, "last_run", run, sizeof(run));
	if (strcmp(state, "idle") == 0)
		printf("idle%s%s\n", strcmp(run, "0") != 0 ? "; last stored run " : "",
		       strcmp(run, "0") != 0 ? run : "");
	else
		printf("%s: wheel %s, %s/%s accepted, %s rejected\n", state, wheel, acc,
		       strcmp(target, "0") == 0 ? "all" : target, rej);
	if (reply_field(line, "time_s", t, sizeof(t))[0]) {
		reply_field(line, "status", st, sizeof(st));
		reply_field(line, "reason", reason, sizeof(reason));
		printf("last hit at %s s: %s%s%s%s\n", t, st, strcmp(reason, "null") ? " (" : "",
		       strcmp(reason, "null") ? reason : "", strcmp(reason, "null") ? ")" : "");
	}
	reply_field(line, "gaps", t, sizeof(t));
	reply_field(line, "overruns", st, sizeof(st));
	if (strcmp(state, "idle") != 0 && (atoi(t) > 0 || atoi(st) > 0))
		printf("stream: %s gap%s, %s overrun%s\n", t, strcmp(t, "1") ? "s" : "", st,
		       strcmp(st, "1") ? "s" : "");
}

/* a watch line for people: a hit with the progress to the target, or how the session ended */
static void print_event(const char *line)
{
	char ev[16], idx[16], t[32], st[16], reason[32], acc[16], target[16], run[24];

	reply_field(line, "event", ev, sizeof(ev));
	if (strcmp(ev, "hit") == 0 || strcmp(ev, "override") == 0) {
		int a, n;
		char bar[21], was[32];

		reply_field(line, "index", idx, sizeof(idx));
		reply_field(line, "time_s", t, sizeof(t));
		reply_field(line, "status", st, sizeof(st));
		reply_field(line, "reason", reason, sizeof(reason));
		reply_field(line, "accepted", acc, sizeof(acc));
		reply_field(line, "target", target, sizeof(target));
		a = atoi(acc), n = atoi(target);
		if (strcmp(ev, "override") == 0) {
			reply_field(line, "overrode", was, sizeof(was));
			printf("hit %s %s by the operator%s%s%s; %d", idx, st,
			       strcmp(was, "null") ? " (was " : " (its automatic verdict again)",
			       strcmp(was, "null") ? was : "", strcmp(was, "null") ? ")" : "", a);
		} else {
			printf("hit %s at %.3f s: %s%s%s%s; %d", idx, atof(t), st,
			       strcmp(reason, "null") ? " (" : "", strcmp(reason, "null") ? reason : "",
			       strcmp(reason, "null") ? ")" : "", a);
		}
		if (n > 0) {
			int fill = a >= n ? 20 : 20 * a / n;

			memset(bar, '#', (size_t)fill);
			memset(bar + fill, '.', (size_t)(20 - fill));
			bar[20] = '\0';
			printf("/%d accepted [%s]\n", n, bar);
		} else {
			printf(" accepted\n");
		}
	} else if (strcmp(ev, "stored") == 0) {
		char rec[1024];

		reply_field(line, "recording", rec, sizeof(rec));
		printf("session stored as run %s%s%s%s\n", reply_field(line, "run_id", run, sizeof(run)),
		       rec[0] ? " (recording " : "", rec, rec[0] ? ")" : "");
	} else if (strcmp(ev, "discarded") == 0) {
		puts("session discarded");
	} else if (strcmp(ev, "device") == 0) {
		reply_field(line, "state", st, sizeof(st));
		puts(strcmp(st, "device_lost") == 0 ? "device lost: reconnecting (hits across the gap "
		     "are rejected)" : "device back: armed");
	} else if (ev[0]) {
		printf("session %s: %s\n", ev, reply_field(line, "error", reason, sizeof(reason)));
	}
}

/*
 * Send one request to the daemon at sock and print its reply (and, for
 * watch, every line after it until the daemon closes). Exit status: 0 when
 * the reply says "ok":true, 1 otherwise.
 */
static int control(const char *sock, const char *cmd, const char *wheel, const char *oper,
		   long averages, const char *notes, bool json)
{
	struct sockaddr_un sa = { .sun_family = AF_UNIX };
	static char req[CTL_MAX_LINE + 2], line[65536];
	FILE *f;
	int fd, rc;

	if (strlen(sock) >= sizeof(sa.sun_path)) {
		log_err("%s: a socket path is at most %zu bytes", sock, sizeof(sa.sun_path) - 1);
		return 2;
	}
	memcpy(sa.sun_path, sock, strlen(sock) + 1);
	if ((f = fmemopen(req, sizeof(req) - 1, "w")) == NULL)
		return 1;
	fprintf(f, "{\"v\":%d,\"cmd\":", CTL_VERSION);
	json_str(f, cmd);
	if (wheel)
		fputs(",\"wheel\":", f), json_str(f, wheel);
	if (oper)
		fputs(",\"operator\":", f), json_str(f, oper);
	if (notes)
		fputs(",\"notes\":", f), json_str(f, notes);
	if (averages >= 0)
		fprintf(f, ",\"averages\":%ld", averages);
	fputs("}\n", f);
	rc = ferror(f);
	fclose(f);
	if (rc) {
		log_err("the request is longer than %d bytes", CTL_MAX_LINE);
		return 2;
	}
	if ((fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0)) < 0 ||
	    connect(fd, (struct sockaddr *)&sa, sizeof(sa)) < 0) {
		log_err("%s: %s (is impactd running?)", sock, strerror(errno));
		if (fd >= 0)
			close(fd);
		return 1;
	}
	if (send(fd, req, strlen(req), MSG_NOSIGNAL) < 0 || read_line(fd, line, sizeof(line)) < 0) {
		log_err("%s: the daemon closed the connection", sock);
		close(fd);
		return 1;
	}
	if (strncmp(line, "{\"v\":1,\"ok\":true", 16) != 0) {
		log_err("%s", line);
		close(fd);
		return 1;
	}
	if (strcmp(cmd, "status") == 0 && !json)
		print_status(line);
	else if (strcmp(cmd, "watch") != 0 || json)
		puts(line);
	else
		printf("watching %s\n", sock);
	if (strcmp(cmd, "watch") == 0) {
		fflush(stdout);
		while (read_line(fd, line, sizeof(line)) == 0) {
			if (json)
				puts(line);
			else
				print_event(line);
			fflush(stdout);
		}
	}
	close(fd);
	return 0;
}

int main(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "db", required_argument, NULL, 'd' },
		{ "json", no_argument, NULL, 'j' },
		{ "csv", no_argument, NULL, 'c' },
		{ "channel", required_argument, NULL, 'C' },
		{ "quantity", required_argument, NULL, 'q' },
		{ "band", required_argument, NULL, 'b' },
		{ "config", required_argument, NULL, 'f' },
		{ "receptance", required_argument, NULL, 'R' },
		{ "theta", required_argument, NULL, 't' },
		{ "step", required_argument, NULL, 'S' },
		{ "sweep", required_argument, NULL, 'w' },
		{ "tolerance", required_argument, NULL, 'T' },
		{ "wheel", required_argument, NULL, 'W' },
		{ "since", required_argument, NULL, 'a' },
		{ "until", required_argument, NULL, 'u' },
		{ "source", required_argument, NULL, 'x' },
		{ "near", required_argument, NULL, 'n' },
		{ "format", required_argument, NULL, 'F' },
		{ "log", no_argument, NULL, 'L' },
		{ "set", required_argument, NULL, 's' },
		{ "output", required_argument, NULL, 'O' },
		{ "plot", required_argument, NULL, 'O' },
		{ "help", no_argument, NULL, 'h' },
		{ "version", no_argument, NULL, 'V' },
		{ "socket", required_argument, NULL, 'k' },
		{ "operator", required_argument, NULL, 'p' },
		{ "notes", required_argument, NULL, 'N' },
		{ "averages", required_argument, NULL, 'A' },
		{ 0 }
	};
	static const char *const quantities[] = {
		"acceleration_spectrum", "accelerance_h1", "accelerance_h2", "receptance_h1",
		"force_spectrum",
	};
	const char *db = NULL, *channel = NULL, *quantity = NULL, *cmd;
	const char *sock = NULL, *oper = NULL, *notes = NULL;
	long averages = -1;
	const char *config = NULL, *receptance = NULL, *sweep = NULL;
	char since[32] = "", until[32] = "";
	struct store_filter filter = { 0 };
	double near = 0;
	int64_t run_b = 0;
	const char *format = NULL, *output = NULL;
	int logx = 0;
	const char *sets[64];
	size_t nsets = 0;
	enum report_fmt fmt = REPORT_TABLE;
	double lo = 0, hi = INFINITY, theta = 0, step = 1, tol = 5;
	int band = 0;
	struct store *st;
	int64_t run = 0;
	int opt, rc;

	log_init("impactctl");
	while ((opt = getopt_long(argc, argv, "ho:", opts, NULL)) != -1) {
		switch (opt) {
		case 'd': db = optarg; break;
		case 'k': sock = optarg; break;
		case 'p': oper = optarg; break;
		case 'N': notes = optarg; break;
		case 'A': {
			double a;

			if (parse_num("--averages", optarg, &a) < 0 || a != floor(a) || a < 0 || a > 100000) {
				log_err("--averages %s: must be a whole number from 0 to 100000", optarg);
				return 2;
			}
			averages = (long)a;
			break;
		}
		case 'V': printf("impactctl %s (%s)\n", version_number, version_rev); return 0;
		case 'j': fmt = REPORT_JSON; break;
		case 'c': fmt = REPORT_CSV; break;
		case 'C': channel = optarg; break;
		case 'q': quantity = optarg; break;
		case 'b':
			if (parse_band(optarg, &lo, &hi) < 0)
				return 2;
			band = 1;
			break;
		case 'f': config = optarg; break;
		case 'R': receptance = optarg; break;
		case 'w': sweep = optarg; break;
		case 't':
			if (parse_num("--theta", optarg, &theta) < 0)
				return 2;
			break;
		case 'S':
			if (parse_num("--step", optarg, &step) < 0 || !(step > 0)) {
				log_err("--step %s: must be a frequency step > 0 Hz", optarg);
				return 2;
			}
			break;
		case 'T':
			if (parse_num("--tolerance", optarg, &tol) < 0 || !(tol > 0 && tol < 100)) {
				log_err("--tolerance %s: must be a percentage between 0 and 100", optarg);
				return 2;
			}
			break;
		case 'W': filter.wheel = optarg; break;
		case 'F': format = optarg; break;
		case 'L': logx = 1; break;
		case 's':
			if (nsets == sizeof(sets) / sizeof(sets[0])) {
				log_err("too many --set options");
				return 2;
			}
			sets[nsets++] = optarg;
			break;
		case 'O':
		case 'o': output = optarg; break;
		case 'x': filter.source = optarg; break;
		case 'a':
			if (parse_date("--since", optarg, 0, since, sizeof(since)) < 0)
				return 2;
			filter.since = since;
			break;
		case 'u':
			if (parse_date("--until", optarg, 1, until, sizeof(until)) < 0)
				return 2;
			filter.until = until;
			break;
		case 'n':
			if (parse_num("--near", optarg, &near) < 0 || !(near > 0)) {
				log_err("--near %s: must be a frequency > 0 Hz", optarg);
				return 2;
			}
			break;
		case 'h': usage(stdout); return 0;
		default: usage(stderr); return 2;
		}
	}
	if (optind >= argc) {
		usage(stderr);
		return 2;
	}
	cmd = argv[optind++];
	if (sock) {
		if (optind < argc) {
			log_err("unexpected argument '%s'", argv[optind]);
			return 2;
		}
		if (strcmp(cmd, "start") == 0 && !filter.wheel) {
			log_err("start needs --wheel ID");
			return 2;
		}
		return control(sock, cmd, filter.wheel, oper, averages, notes, fmt == REPORT_JSON);
	}
	if (strcmp(cmd, "model") == 0) {
		static struct cfg c;
		char key[64];
		double slo, shi, sstep;

		if (optind < argc) {
			log_err("unexpected argument '%s'", argv[optind]);
			return 2;
		}
		if ((config ? cfg_load(&c, config) : cfg_defaults(&c)) < 0)
			return 2;
		if (sweep) {
			if (parse_sweep(sweep, key, sizeof(key), &slo, &shi, &sstep) < 0)
				return 2;
			if (output)
				return plot_model_sweep(&c.wheel, key, slo, shi, sstep, output) < 0 ? 1 : 0;
			return model_print_sweep(&c.wheel, key, slo, shi, sstep, fmt, stdout) < 0 ? 2 : 0;
		}
		if (receptance) {
			int axial = strcmp(receptance, "axial") == 0;

			if (!axial && strcmp(receptance, "radial") != 0) {
				log_err("--receptance %s: radial or axial", receptance);
				return 2;
			}
			if (!band) {		/* the paper's Fig. 8 range */
				lo = 100;
				hi = 5000;
			}
			if (!(lo > 0) || (hi - lo) / step > 1e7) {
				log_err("--band: the receptance needs 0 < LO, and at most 1e7 steps");
				return 2;
			}
			if (output)
				return plot_model_receptance(&c.wheel, axial, theta * M_PI / 180, lo, hi,
							     output) < 0 ? 1 : 0;
			return model_print_receptance(&c.wheel, axial, theta * M_PI / 180, lo, hi, step,
						      fmt == REPORT_TABLE ? REPORT_CSV : fmt, stdout) < 0 ? 2 : 0;
		}
		return model_print_modes(&c.wheel, fmt, stdout) < 0 ? 1 : 0;
	}
	if (strcmp(cmd, "runs") != 0 && strcmp(cmd, "impacts") != 0 && strcmp(cmd, "peaks") != 0 &&
	    strcmp(cmd, "spectrum") != 0 && strcmp(cmd, "compare") != 0 &&
	    strcmp(cmd, "show") != 0 && strcmp(cmd, "diff") != 0 && strcmp(cmd, "trend") != 0 &&
	    strcmp(cmd, "export") != 0 && strcmp(cmd, "plot") != 0 && strcmp(cmd, "reprocess") != 0) {
		log_err("unknown command '%s'", cmd);
		usage(stderr);
		return 2;
	}
	if (strcmp(cmd, "runs") != 0 && strcmp(cmd, "trend") != 0) {
		if (optind >= argc) {
			log_err("%s: needs a run id", cmd);
			return 2;
		}
		if (parse_run(argv[optind++], &run) < 0)
			return 2;
	}
	if (strcmp(cmd, "diff") == 0) {
		if (optind >= argc) {
			log_err("diff: needs two run ids");
			return 2;
		}
		if (parse_run(argv[optind++], &run_b) < 0)
			return 2;
	}
	if (strcmp(cmd, "export") == 0) {
		enum export_fmt ef;

		if (format == NULL || export_parse_format(format, &ef) < 0) {
			log_err("export: --format uff58, csv or json is required");
			return 2;
		}
		if (output == NULL) {
			log_err("export: -o FILE is required");
			return 2;
		}
	}
	if (strcmp(cmd, "plot") == 0 && output == NULL) {
		log_err("plot: -o FILE.png or FILE.svg is required");
		return 2;
	}
	if (strcmp(cmd, "trend") == 0 && filter.wheel == NULL) {
		log_err("trend: --wheel ID is required");
		return 2;
	}
	if (optind < argc) {
		log_err("unexpected argument '%s'", argv[optind]);
		return 2;
	}
	if (db == NULL) {
		log_err("--db FILE is required");
		return 2;
	}
	if (quantity) {
		bool known = false;

		for (size_t i = 0; i < sizeof(quantities) / sizeof(quantities[0]); i++)
			known |= strcmp(quantity, quantities[i]) == 0;
		if (!known) {
			log_err("--quantity %s: unknown (acceleration_spectrum, accelerance_h1, "
				"accelerance_h2, receptance_h1, force_spectrum)", quantity);
			return 2;
		}
	}
	if (strcmp(cmd, "spectrum") == 0) {
		if (channel == NULL) {
			log_err("spectrum: --channel NAME is required");
			return 2;
		}
		if (fmt == REPORT_TABLE)
			fmt = REPORT_CSV;	/* a spectrum is a column of numbers */
	}
	if (strcmp(cmd, "reprocess") == 0)
		return reprocess(db, run, sets, nsets, fmt);
	if (store_open(&st, db, STORE_RO) < 0)
		return 1;
	if (strcmp(cmd, "runs") == 0)
		rc = report_runs(st, &filter, fmt, stdout);
	else if (strcmp(cmd, "plot") == 0)
		rc = plot_run(st, run, channel, quantity, logx, output);
	else if (strcmp(cmd, "export") == 0) {
		enum export_fmt ef;

		export_parse_format(format, &ef);
		rc = export_run(st, run, ef, output);
	} else if (strcmp(cmd, "show") == 0)
		rc = report_show(st, run, fmt, stdout);
	else if (strcmp(cmd, "diff") == 0)
		rc = history_diff(st, run, run_b, tol / 100, fmt, stdout);
	else if (strcmp(cmd, "trend") == 0)
		rc = history_trend(st, filter.wheel, channel ? channel : "radial", near, tol / 100, fmt,
				   stdout);
	else if (strcmp(cmd, "impacts") == 0)
		rc = report_impacts(st, run, fmt, stdout);
	else if (strcmp(cmd, "peaks") == 0)
		rc = report_peaks(st, run, fmt, stdout);
	else if (strcmp(cmd, "compare") == 0)
		rc = model_compare(st, run, tol / 100, fmt, stdout);
	else
		rc = report_spectrum(st, run, channel, quantity, lo, hi, fmt, stdout);
	store_close(st);
	if (fflush(stdout) != 0) {
		log_err("cannot write the output");
		return 1;
	}
	return rc < 0 ? 1 : 0;
}
