/*
 * cli.h - impactctl's commands as a table, and what they share.
 *
 * Each subcommand is one struct cli_cmd: its name, its usage line, a line
 * saying what it does, and its handler, which parses its own options
 * (cli_getopt) and positional arguments. The tables live with their
 * audience: cli_query.h (stored runs), cli_model.h (the wheel model),
 * cli_session.h (the daemon's sessions). An option a command does not
 * take is its error, naming both; `impactctl help CMD` and `CMD --help`
 * print the usage line. This module also parses the values options take
 * (run ids, numbers, bands, dates), each error naming the option. It does
 * not query, compute or print results itself.
 *
 * Exit status of a handler: 0 done, 1 the work failed, 2 bad usage.
 * Called from impactctl's one thread.
 */
#ifndef IMPACTD_CLI_H
#define IMPACTD_CLI_H

#include <getopt.h>
#include <stddef.h>
#include <stdint.h>
#include <stdbool.h>
#include <stdio.h>

#include "report.h"

/* What every command may use: the global options. */
struct cli_ctx {
	const char *db;			/* --db FILE, or NULL */
	const char *socket;		/* --socket PATH, or NULL */
	bool db_default, socket_default;	/* taken from the configuration `from` names */
	const char *from;		/* "/etc/impactd/impactd.conf", "the built-in defaults" */
	const char *stand;		/* [store] stand of that configuration ("" = the host name) */
};

struct cli_cmd {
	const char *name;		/* "runs" */
	const char *usage;		/* its arguments: "[--wheel ID] [--json|--csv]" */
	const char *help;		/* what it does, one line */
	int (*main)(const struct cli_ctx *ctx, int argc, char **argv);	/* argv[0]: name */
};

/* The options every table may hold: the output formats. */
#define CLI_OPT_JSON { "json", no_argument, NULL, 'j' }
#define CLI_OPT_CSV { "csv", no_argument, NULL, 'c' }

/* One command's parse: its options, and the format asked for. */
struct cli_args {
	const struct cli_cmd *cmd;
	int argc;
	char **argv;
	enum report_fmt fmt;		/* REPORT_TABLE unless --json or --csv */
	int next;			/* after the options: argv[next] is the first positional */
};

/*
 * Start parsing argv [argc] (argv[0] the command's name) for cmd. Then
 * cli_getopt returns each option's val in turn (getopt_long over opts,
 * and the short options in shorts, "o:" say; 'j' and 'c' are taken here
 * and set a->fmt), 0 at the end (a->next set), or -1 after logging an
 * option the command does not take or one without its value. A val that
 * is not in shorts is a long option only. --help (or -h) prints the
 * command's usage and exits 0.
 */
void cli_args_init(struct cli_args *a, const struct cli_cmd *cmd, int argc, char **argv);
int cli_getopt(struct cli_args *a, const char *shorts, const struct option *opts);
/* The positional arguments left: want exactly n (their names for the message). 0 or -1 (logged). */
int cli_positionals(const struct cli_args *a, int n, const char *names);

/* Needs ctx->db (the message names the command). 0 or -1 (logged). */
int cli_need_db(const struct cli_ctx *ctx, const struct cli_cmd *cmd);

/* Value parsers; each returns 0, or -1 after logging what is wrong, naming the option. */
int cli_parse_run(const char *s, int64_t *out);
int cli_parse_num(const char *opt, const char *s, double *v);
int cli_parse_tolerance(const char *s, double *tol);	/* a percentage in (0, 100) */
int cli_parse_limit(const char *opt, const char *s, double *pct);	/* a percentage >= 0 */
int cli_parse_band(const char *s, double *lo, double *hi);	/* LO:HI, 0 <= LO < HI [Hz] */
int cli_parse_date(const char *opt, const char *s, int end_of_day, char *out, size_t len);
int cli_parse_quantity(const char *s);	/* a stored quantity's name (quantity.h) */

struct store;
/* A query's work on the open store: 0, a negative errno (logged), or > 0: a check failed (logged). */
typedef int (*cli_query_fn)(struct store *st, const void *arg);
struct pgstore_scope;
/*
 * Open ctx->db read-only, run fn with arg, close, flush stdout. A central
 * store (a postgresql:// URL) is read through a temporary SQLite copy of
 * the runs scope names (pgstore_fetch), so fn prints what it prints for a
 * stand. Returns the exit status: 0, or 1 when the store, the query or the
 * output failed.
 */
int cli_query(const struct cli_ctx *ctx, const struct pgstore_scope *scope, cli_query_fn fn,
	      const void *arg);

/* Print a command's usage line to f. */
void cli_usage(FILE *f, const struct cli_cmd *cmd);

#endif
