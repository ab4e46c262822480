/*
 * webhttp.h - the HTTP server behind web.h, as the part "web" (mod.h):
 * the one table the shared object exports. Only web.c uses it; the calls
 * are web.h's, with its contract and threads.
 */
#ifndef IMPACTD_WEBHTTP_H
#define IMPACTD_WEBHTTP_H

#include "web.h"

struct webhttp_ops {
	int (*open)(struct web **out, const struct web_params *p);	/* web_open */
	void (*close)(struct web *w);					/* web_close, w not NULL */
	int (*get_port)(const struct web *w);				/* web_get_port */
	void (*broadcast)(struct web *w, const char *line);		/* web_broadcast, w not NULL */
};

extern const struct webhttp_ops webhttp_ops;

#endif
