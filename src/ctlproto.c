/*
 * ctlproto.c - the control socket's protocol (see ctlproto.h).
 *
 * A strict reader of one flat JSON object (RFC 8259 values, no nesting):
 * a cursor over [p, end), every read bounds-checked against end.
 */
#include "ctlproto.h"
#include "text.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const cmd_names[] = {
	[CTL_STATUS] = "status", [CTL_START] = "start", [CTL_STOP] = "stop", [CTL_ABORT] = "abort",
	[CTL_WATCH] = "watch", [CTL_ACCEPT_LAST] = "accept-last", [CTL_REJECT_LAST] = "reject-last",
	[CTL_ACCEPT] = "accept", [CTL_REJECT] = "reject", [CTL_HIT] = "hit", [CTL_LEVEL] = "level",
};

const char *const ctl_setting_key[CTL_SETTINGS] = {
	"trigger_channel", "trigger_level", "pretrigger", "window", "block",
};
const char *const ctl_setting_cfg[CTL_SETTINGS] = {
	"trigger.channel", "trigger.level", "trigger.pretrigger", "analysis.window", "analysis.block",
};

const char *ctl_cmd_name(enum ctl_cmd cmd)
{
	return (unsigned)cmd < sizeof(cmd_names) / sizeof(cmd_names[0]) ? cmd_names[cmd] : "?";
}

struct cur {
	const char *p, *start, *end;
	char *err;
	size_t errlen;
};

static int fail(struct cur *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static int fail(struct cur *c, const char *fmt, ...)
{
	va_list ap;
	int n = snprintf(c->err, c->errlen, "at byte %td: ", c->p - c->start);

	va_start(ap, fmt);
	if (n >= 0 && (size_t)n < c->errlen)
		vsnprintf(c->err + n, c->errlen - (size_t)n, fmt, ap);
	va_end(ap);
	return -EINVAL;
}

static void skip_ws(struct cur *c)
{
	while (c->p < c->end && (*c->p == ' ' || *c->p == '\t' || *c->p == '\r' || *c->p == '\n'))
		c->p++;
}

static int hexval(char h)
{
	return h >= '0' && h <= '9' ? h - '0' : h >= 'a' && h <= 'f' ? h - 'a' + 10
	       : h >= 'A' && h <= 'F' ? h - 'A' + 10 : -1;
}

/* A JSON string into out [size: len]; ASCII escapes only. */
static int read_string(struct cur *c, char *out, size_t len)
{
	size_t n = 0;

	if (c->p >= c->end || *c->p != '"')
		return fail(c, "expected a string");
	c->p++;
	while (c->p < c->end && *c->p != '"') {
		unsigned char ch = (unsigned char)*c->p++;

		if (ch < 0x20)
			return fail(c, "a control character inside a string");
		if (ch == '\\') {
			if (c->p >= c->end)
				return fail(c, "the string ends inside an escape");
			switch (*c->p++) {
			case '"': ch = '"'; break;
			case '\\': ch = '\\'; break;
			case '/': ch = '/'; break;
			case 'b': ch = '\b'; break;
			case 'f': ch = '\f'; break;
			case 'n': ch = '\n'; break;
			case 'r': ch = '\r'; break;
			case 't': ch = '\t'; break;
			case 'u': {
				int v = 0;

				if (c->end - c->p < 4)
					return fail(c, "a short \\u escape");
				for (int i = 0; i < 4; i++) {
					int h = hexval(c->p[i]);

					if (h < 0)
						return fail(c, "a bad \\u escape");
					v = v * 16 + h;
				}
				c->p += 4;
				if (v == 0 || v > 0x7f)
					return fail(c, "only ASCII \\u escapes are accepted");
				ch = (unsigned char)v;
				break;
			}
			default:
				return fail(c, "an unknown escape");
			}
		}
		if (n + 1 >= len)
			return fail(c, "a string longer than %zu bytes", len - 1);
		out[n++] = (char)ch;
	}
	if (c->p >= c->end)
		return fail(c, "the string is not closed");
	c->p++;
	out[n] = '\0';
	return 0;
}

enum vtype { V_STRING, V_NUMBER, V_BOOL, V_NULL };

struct value {
	enum vtype type;
	char s[CTL_MAX_TEXT];
	double num;
	bool b;
};

/* 1 when s is exactly -?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)? (RFC 8259) */
static int json_number(const char *s)
{
	if (*s == '-')
		s++;
	if (*s == '0')
		s++;
	else if (*s >= '1' && *s <= '9')
		while (*s >= '0' && *s <= '9')
			s++;
	else
		return 0;
	if (*s == '.') {
		if (!(*++s >= '0' && *s <= '9'))
			return 0;
		while (*s >= '0' && *s <= '9')
			s++;
	}
	if (*s == 'e' || *s == 'E') {
		s++;
		if (*s == '+' || *s == '-')
			s++;
		if (!(*s >= '0' && *s <= '9'))
			return 0;
		while (*s >= '0' && *s <= '9')
			s++;
	}
	return *s == '\0';
}

static int read_value(struct cur *c, struct value *v)
{
	if (c->p >= c->end)
		return fail(c, "expected a value");
	if (*c->p == '"') {
		v->type = V_STRING;
		return read_string(c, v->s, sizeof(v->s));
	}
	if (*c->p == '{' || *c->p == '[')
		return fail(c, "nested values are not part of the protocol");
	if (c->end - c->p >= 4 && memcmp(c->p, "true", 4) == 0) {
		v->type = V_BOOL, v->b = true, c->p += 4;
		return 0;
	}
	if (c->end - c->p >= 5 && memcmp(c->p, "false", 5) == 0) {
		v->type = V_BOOL, v->b = false, c->p += 5;
		return 0;
	}
	if (c->end - c->p >= 4 && memcmp(c->p, "null", 4) == 0) {
		v->type = V_NULL, c->p += 4;
		return 0;
	}
	{
		/* the number's characters copied out, checked, then converted */
		char num[64];
		size_t n = 0;
		const char *q = c->p;

		while (q < c->end && n < sizeof(num) - 1 &&
		       (strchr("+-.eE", *q) || (*q >= '0' && *q <= '9')))
			num[n++] = *q++;
		num[n] = '\0';
		if (n == 0 || n == sizeof(num) - 1)
			return fail(c, "expected a value");
		{
			char *e;
			double d = strtod(num, &e);

			if (*e != '\0' || !isfinite(d) || !json_number(num))
				return fail(c, "'%s' is not a JSON number", num);
			v->type = V_NUMBER;
			v->num = d;
		}
		c->p = q;
		return 0;
	}
}

static int want_string(struct cur *c, const char *key, const struct value *v, char *out, size_t len)
{
	if (v->type != V_STRING)
		return fail(c, "\"%s\" must be a string", key);
	if (strlen(v->s) >= len)
		return fail(c, "\"%s\" is longer than %zu bytes", key, len - 1);
	memcpy(out, v->s, strlen(v->s) + 1);
	return 0;
}

/* What the members said, besides req's fields. */
struct seen {
	bool v, cmd, wheel, index;
	char cmd_name[CTL_MAX_TEXT];
};

/* One member "key": v of the request object. 0 or a negative errno (err set). */
static int take_member(struct cur *c, const char *key, struct value *v, struct ctl_request *req,
		       struct seen *seen)
{
	int rc = 0;

	if (strcmp(key, "v") == 0) {
		if (v->type != V_NUMBER || v->num != floor(v->num))
			return fail(c, "\"v\" must be a whole number");
		req->version = v->num > 1e6 ? 1000000 : v->num < -1e6 ? -1000000 : (int)v->num;
		seen->v = true;
	} else if (strcmp(key, "cmd") == 0) {
		rc = want_string(c, key, v, seen->cmd_name, sizeof(seen->cmd_name));
		seen->cmd = true;
	} else if (strcmp(key, "wheel") == 0) {
		rc = want_string(c, key, v, req->wheel, sizeof(req->wheel));
		seen->wheel = req->wheel[0] != '\0';
	} else if (strcmp(key, "operator") == 0) {
		rc = want_string(c, key, v, req->operator_, sizeof(req->operator_));
	} else if (strcmp(key, "notes") == 0) {
		rc = want_string(c, key, v, req->notes, sizeof(req->notes));
	} else if (strcmp(key, "averages") == 0) {
		if (v->type != V_NUMBER || v->num != floor(v->num) || v->num < 0 || v->num > 100000)
			return fail(c, "\"averages\" must be a whole number from 0 to 100000");
		req->averages = (int)v->num;
	} else if (strcmp(key, "force") == 0) {
		if (v->type != V_BOOL)
			return fail(c, "\"force\" must be true or false");
		req->force = v->b;
	} else if (strcmp(key, "index") == 0) {
		if (v->type != V_NUMBER || v->num != floor(v->num) || v->num < 1 || v->num > 1e9)
			return fail(c, "\"index\" must be a hit's number, from 1");
		req->index = (int)v->num;
		seen->index = true;
	}
	for (int i = 0; i < CTL_SETTINGS; i++) {
		if (strcmp(key, ctl_setting_key[i]) != 0)
			continue;
		if (v->type == V_NUMBER)	/* the configuration parses it, and says what is wrong */
			text_number(req->setting[i], sizeof(req->setting[i]), v->num);
		else
			rc = want_string(c, key, v, req->setting[i], sizeof(req->setting[i]));
	}
	/* other keys are ignored: newer clients may send more */
	return rc;
}

/* The members of the object, after its '{', up to and with its '}'. */
static int read_members(struct cur *c, struct ctl_request *req, struct seen *seen)
{
	int rc;

	skip_ws(c);
	if (c->p < c->end && *c->p == '}') {
		c->p++;
		return 0;
	}
	for (;;) {
		char key[64];
		struct value v;

		skip_ws(c);
		if ((rc = read_string(c, key, sizeof(key))) < 0)
			return rc;
		skip_ws(c);
		if (c->p >= c->end || *c->p != ':')
			return fail(c, "expected ':' after \"%s\"", key);
		c->p++;
		skip_ws(c);
		if ((rc = read_value(c, &v)) < 0 || (rc = take_member(c, key, &v, req, seen)) < 0)
			return rc;
		skip_ws(c);
		if (c->p < c->end && *c->p == ',') {
			c->p++;
			continue;
		}
		if (c->p < c->end && *c->p == '}') {
			c->p++;
			return 0;
		}
		return fail(c, "expected ',' or '}'");
	}
}

int ctl_parse(const char *line, size_t len, struct ctl_request *req, char *err, size_t errlen)
{
	struct cur c = { line, line, line + len, err, errlen };
	struct seen seen = { 0 };
	int rc;

	if (errlen)
		err[0] = '\0';
	if (len > CTL_MAX_LINE) {
		snprintf(err, errlen, "a request longer than %d bytes", CTL_MAX_LINE);
		return -E2BIG;
	}
	memset(req, 0, sizeof(*req));
	skip_ws(&c);
	if (c.p >= c.end || *c.p != '{')
		return fail(&c, "a request is a JSON object");
	c.p++;
	if ((rc = read_members(&c, req, &seen)) < 0)
		return rc;
	skip_ws(&c);
	if (c.p != c.end)
		return fail(&c, "text after the object");
	if (!seen.v) {
		snprintf(err, errlen, "\"v\" (the protocol version) is missing");
		return -EINVAL;
	}
	if (req->version != CTL_VERSION) {
		snprintf(err, errlen, "protocol version %d is not spoken here (version %d is)",
			 req->version, CTL_VERSION);
		return -EINVAL;
	}
	if (!seen.cmd) {
		snprintf(err, errlen, "\"cmd\" is missing");
		return -EINVAL;
	}
	for (size_t i = 0; i < sizeof(cmd_names) / sizeof(cmd_names[0]); i++)
		if (strcmp(seen.cmd_name, cmd_names[i]) == 0) {
			req->cmd = (enum ctl_cmd)i;
			if (req->cmd == CTL_START && !seen.wheel) {
				snprintf(err, errlen, "start needs a \"wheel\"");
				return -EINVAL;
			}
			if ((req->cmd == CTL_ACCEPT || req->cmd == CTL_REJECT || req->cmd == CTL_HIT) &&
			    !seen.index) {
				snprintf(err, errlen, "%s needs the hit's \"index\"", cmd_names[i]);
				return -EINVAL;
			}
			return 0;
		}
	snprintf(err, errlen, "unknown command '%.64s'", seen.cmd_name);
	return -EINVAL;
}
