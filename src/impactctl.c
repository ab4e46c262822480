/*
 * impactctl.c - the command-line client: stored runs (cli_query.h), the
 * wheel model (cli_model.h) and the daemon's sessions (cli_session.h).
 *
 * main parses the global options (--db, --socket, --version, --help) up to
 * the command's name, then hands the rest to that command's entry in the
 * table, which parses its own options. Exit status: 0, 1 when the work
 * failed (no such run, channel or quantity; a foreign file; the daemon
 * said no), 2 for bad usage.
 *
 * Without --db or --socket, they come from the system configuration:
 * [store] db and [daemon] socket of $IMPACTD_CONF, else of
 * /etc/impactd/impactd.conf when it exists, else the built-in defaults.
 */
#include "cfg.h"
#include "cli.h"
#include "cli_check.h"
#include "cli_edit.h"
#include "cli_model.h"
#include "cli_query.h"
#include "cli_session.h"
#include "cli_sync.h"
#include "log.h"
#include "version.h"

#include <errno.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define SYSTEM_CONF "/etc/impactd/impactd.conf"

static const struct cli_cmd *const tables[] = { cli_query_cmds, cli_check_cmds, cli_edit_cmds, cli_model_cmds,
						 cli_sync_cmds, cli_session_cmds };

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

/*
 * --db and --socket not given: from the system configuration, or the
 * built-in ones. 0, or -1 after saying why ($IMPACTD_CONF names a file that
 * cannot be read, or a configuration with errors).
 */
static int system_defaults(struct cli_ctx *ctx)
{
	static struct cfg c;
	const char *env = getenv("IMPACTD_CONF"), *path = env && env[0] ? env : SYSTEM_CONF;

	if (ctx->db && ctx->socket)
		return 0;
	if ((env && env[0]) || access(path, F_OK) == 0) {
		int rc = cfg_load(&c, path);

		if (rc < 0 && rc != -EINVAL)	/* cfg_load said what else was wrong */
			log_err("%s%s: %s", env && env[0] ? "IMPACTD_CONF=" : "", path, strerror(-rc));
		if (rc < 0 && env && env[0]) {
			log_err("no defaults for --db and --socket from %s (give them, or mend it)", path);
			return -1;
		}
		if (rc < 0) {	/* the system's: the built-in paths, and the administrator told */
			log_warn("%s: not used for defaults; the built-in ones instead", path);
			cfg_defaults(&c);
		}
	} else {
		cfg_defaults(&c);
	}
	ctx->from = strcmp(c.origin, "<defaults>") == 0 ? "the built-in defaults" : c.origin;
	if (ctx->db == NULL) {
		ctx->db = c.store.db;
		ctx->db_default = true;
	}
	if (ctx->socket == NULL) {
		ctx->socket = c.daemon.socket;
		ctx->socket_default = true;
	}
	ctx->stand = c.store.stand;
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
		return system_defaults(&ctx) < 0 ? 2 : c->main(&ctx, argc, argv);
	if (ctx.socket)		/* the daemon may know it: it says so if not */
		return cli_session_forward(&ctx, argc, argv);
	log_err("unknown command '%s' (impactctl help: the commands)", argv[0]);
	return 2;
}
