/*
 * web.c - web.h's calls, in front of the HTTP server that is loaded with
 * the first web_open (the part "web", webhttp.h), and the action token.
 */
#include "web.h"
#include "webhttp.h"
#include "log.h"
#include "mod.h"

#include <errno.h>
#include <stdio.h>
#include <sys/random.h>

static const struct webhttp_ops *ops;	/* set by the first web_open, from the daemon's loop */

int web_load(void)
{
	const void *t;
	int rc;

	if (ops == NULL) {
		if ((rc = mod_get("web", "webhttp_ops", &t)) < 0) {
			log_err("the page is not served");
			return rc;
		}
		ops = t;
	}
	return 0;
}

int web_open(struct web **out, const struct web_params *p)
{
	int rc = web_load();

	return rc < 0 ? rc : ops->open(out, p);
}

void web_close(struct web *w)
{
	if (w != NULL)
		ops->close(w);
}

int web_get_port(const struct web *w)
{
	return ops->get_port(w);
}

void web_broadcast(struct web *w, const char *line)
{
	if (w != NULL)
		ops->broadcast(w, line);
}

int web_make_token(char *hex)
{
	unsigned char b[WEB_TOKEN_HEX / 2];

	if (getrandom(b, sizeof(b), 0) != (ssize_t)sizeof(b))
		return -errno;
	for (size_t i = 0; i < sizeof(b); i++)
		snprintf(hex + 2 * i, 3, "%02x", b[i]);
	return 0;
}
