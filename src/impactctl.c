/*
 * impactctl.c - the command-line client: stored runs (cli_query.h), the
 * wheel model (cli_model.h) and the daemon's sessions (cli_session.h).
 *
 * main parses the global options (--db, --socket, --version, --help) up to
 * the command's name, then hands the rest to that command's entry in the
 * table, which parses its own options. Exit status: 0, 1 when the work
 * failed (no such run, channel or quantity; a foreign file; the daemon
 * said no), 2 for bad usage.
 */
#include "cli.h"
#include "cli_check.h"
#include "cli_edit.h"
#include "cli_model.h"
#include "cli_query.h"
#include "cli_session.h"
#include "log.h"
#include "version.h"

#include <getopt.h>
#include <stdio.h>
#include <string.h>

static const struct cli_cmd *const tables[] = { cli_query_cmds, cli_check_cmds, cli_edit_cmds, cli_model_cmds,
						 cli_session_cmds };

static const struct cli_cmd *find(const char *name)
{
	for (size_t t = 0; t < sizeof(tables) / sizeof(tables[0]); t++)
		for (const struct cli_cmd *c = tables[t]; c->name; c++)
			if (strcmp(c->name, name) == 0)
				return c;
	return NULL;
}

/* The usage of every command, or of one: `impactctl help [CMD]`, --help. */
static int help(FILE *f, const char *name)
{
	const struct cli_cmd *c = name ? find(name) : NULL;

	if (name && c == NULL) {
		log_err("unknown command '%s'", name);
		return 2;
	}
	if (c) {
		cli_usage(f, c);
		return 0;
	}
	fputs("usage: impactctl [--db FILE] [--socket PATH] COMMAND [ARGS]\n"
	      "       impactctl help [COMMAND] | --version\n", f);
	for (size_t t = 0; t < sizeof(tables) / sizeof(tables[0]); t++) {
		fputc('\n', f);
		for (c = tables[t]; c->name; c++)
			fprintf(f, "  %s %s\n", c->name, c->usage);
	}
	return 0;
}

int main(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "db", required_argument, NULL, 'd' }, { "socket", required_argument, NULL, 'k' },
		{ "help", no_argument, NULL, 'h' }, { "version", no_argument, NULL, 'V' }, { 0 }
	};
	struct cli_ctx ctx = { 0 };
	const struct cli_cmd *c;
	int opt;

	log_init("impactctl");
	while ((opt = getopt_long(argc, argv, "+h", opts, NULL)) != -1) {	/* up to the command */
		switch (opt) {
		case 'd': ctx.db = optarg; break;
		case 'k': ctx.socket = optarg; break;
		case 'V': printf("impactctl %s (%s)\n", version_number, version_rev); return 0;
		case 'h': return help(stdout, NULL);
		default: help(stderr, NULL); return 2;
		}
	}
	if (optind >= argc) {
		help(stderr, NULL);
		return 2;
	}
	argc -= optind, argv += optind;
	if (strcmp(argv[0], "help") == 0)
		return help(stdout, argc > 1 ? argv[1] : NULL);
	if ((c = find(argv[0])) != NULL)
		return c->main(&ctx, argc, argv);
	if (ctx.socket)		/* the daemon may know it: it says so if not */
		return cli_session_forward(&ctx, argc, argv);
	log_err("unknown command '%s' (impactctl help: the commands)", argv[0]);
	return 2;
}
