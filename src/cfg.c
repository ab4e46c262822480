/*
 * cfg.c - the configuration: embedded defaults, INI files, validation.
 *
 * Scalar keys are described once, in cfg_keys[]: section, name, type,
 * range. The parser, the validator and cfg_format all walk that table, so a
 * key cannot be parsed one way and written back another. Channel sections
 * ([channel NAME]) are the only repeated sections and are handled apart.
 */
#include "cfg.h"
#include "mod.h"
#include "cfg_int.h"
#include "cfgfile.h"
#include "log.h"
#include "text.h"

#include <errno.h>
#include <ini.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

enum key_type { K_STR, K_DBL, K_INT, K_SIZE, K_WIN, K_DRIVER, K_BOOL };

struct key {
	const char *sec;
	const char *name;
	enum key_type type;
	size_t off;		/* offset in struct cfg */
	size_t len;		/* K_STR: buffer size */
	double lo, hi;		/* numeric range */
	bool lo_open;		/* lo itself is not allowed */
};

#define OFF(f) offsetof(struct cfg, f)
#define STR(s, k, f) { s, k, K_STR, OFF(f), sizeof(((struct cfg *)0)->f), 0, 0, false }
#define NUM(s, k, t, f, lo, hi, open) { s, k, t, OFF(f), 0, lo, hi, open }

static const struct key cfg_keys[] = {
	{ "acquisition", "driver", K_DRIVER, OFF(acq.driver), sizeof(((struct cfg *)0)->acq.driver), 0, 0, false },
	STR("acquisition", "file", acq.file),
	NUM("acquisition", "sample_rate", K_DBL, acq.sample_rate, 0, 1e6, true),
	NUM("acquisition", "range_v", K_DBL, acq.range_v, 0, 1000, true),
	NUM("acquisition", "decoders", K_INT, acq.decoders, 1, 2, false),
	STR("acquisition", "uri", acq.uri),
	STR("acquisition", "device", acq.device),
	STR("trigger", "channel", trig.channel),
	NUM("trigger", "level", K_DBL, trig.level, 0, 1e9, true),
	NUM("trigger", "pretrigger", K_DBL, trig.pretrigger, 0, 10, false),
	NUM("trigger", "holdoff", K_DBL, trig.holdoff, 0, 3600, false),
	NUM("analysis", "block", K_SIZE, an.block, 64, 1 << 22, false),
	NUM("analysis", "averages", K_INT, an.averages, 0, 100000, false),
	{ "analysis", "window", K_WIN, OFF(an.window), 0, 0, 0, false },
	NUM("analysis", "exp_end", K_DBL, an.exp_end, 0, 1, true),
	NUM("analysis", "force_window", K_DBL, an.force_window, 0, 10, true),
	NUM("analysis", "fmin", K_DBL, an.fmin, 0, 1e6, false),
	NUM("analysis", "fmax", K_DBL, an.fmax, 0, 1e6, true),
	NUM("analysis", "peak_prominence_db", K_DBL, an.peak_prominence_db, 0, 200, true),
	STR("store", "db", store.db),
	{ "store", "keep_records", K_BOOL, OFF(store.keep_records), 0, 0, 0, false },
	STR("store", "stand", store.stand),
	STR("sync", "url", sync.url),
	NUM("wheel", "radius", K_DBL, wheel.radius, 0, 10, true),
	NUM("wheel", "tread_width", K_DBL, wheel.tread_width, 0, 1, true),
	NUM("wheel", "tread_thickness", K_DBL, wheel.tread_thickness, 0, 1, true),
	NUM("wheel", "web_thickness", K_DBL, wheel.web_thickness, 0, 1, true),
	NUM("wheel", "youngs_modulus", K_DBL, wheel.youngs_modulus, 0, 1e13, true),
	NUM("wheel", "poisson_ratio", K_DBL, wheel.poisson_ratio, 0, 0.5, true),
	NUM("wheel", "density", K_DBL, wheel.density, 0, 1e5, true),
	NUM("wheel", "hub_mass", K_DBL, wheel.hub_mass, 0, 1e6, true),
	NUM("wheel", "loss_factor", K_DBL, wheel.loss_factor, 0, 1, true),
	NUM("wheel", "modes", K_INT, wheel.modes, 2, 200, false),
	STR("daemon", "socket", daemon.socket),
	STR("daemon", "socket_group", daemon.socket_group),
	STR("daemon", "http", daemon.http),
	STR("daemon", "www", daemon.www),
	{ "daemon", "store_on_term", K_BOOL, OFF(daemon.store_on_term), 0, 0, 0, false },
	{ "daemon", "record", K_BOOL, OFF(daemon.record), 0, 0, 0, false },
	STR("daemon", "record_dir", daemon.record_dir),
};
#define NKEYS (sizeof(cfg_keys) / sizeof(cfg_keys[0]))

_Static_assert(NKEYS <= sizeof(((struct cfg *)0)->set_line) / sizeof(int), "set_line too small");

static const char *const win_names[] = { [CFG_WIN_RECT] = "rect", [CFG_WIN_EXP] = "exponential" };

int cfg_key(size_t i, const char **section, const char **name)
{
	if (i >= NKEYS)
		return -ENOENT;
	*section = cfg_keys[i].sec;
	*name = cfg_keys[i].name;
	return 0;
}

const char *cfg_window_name(enum cfg_window w)
{
	return w <= CFG_WIN_EXP ? win_names[w] : "?";
}

int cfg_int_key_index(const char *sec, const char *name)
{
	for (size_t i = 0; i < NKEYS; i++)
		if (strcmp(cfg_keys[i].sec, sec) == 0 && strcmp(cfg_keys[i].name, name) == 0)
			return (int)i;
	return -1;
}

static void add_channel(struct cfg *c, const char *name, int index, enum cfg_chan_kind kind,
			double sens)
{
	struct cfg_channel *ch = &c->ch[c->nch++];

	snprintf(ch->name, sizeof(ch->name), "%s", name);
	ch->index = index;
	ch->kind = kind;
	ch->sensitivity = sens;
}

/*
 * Where make install puts the page: PREFIX/share/impactd/www, PREFIX being
 * the directory above the program's own (PREFIX/sbin/impactd), so any
 * PREFIX works. "" when the program's path is unknown.
 */
static void default_www(char *out, size_t len)
{
	char dir[CFG_PATH_MAX], *slash;

	out[0] = '\0';
	if (mod_exe_dir(dir, sizeof(dir)) < 0 || (slash = strrchr(dir, '/')) == NULL)
		return;
	*slash = '\0';			/* PREFIX, from PREFIX/sbin */
	if ((size_t)snprintf(out, len, "%s/share/impactd/www", dir) >= len)
		out[0] = '\0';
}

int cfg_defaults(struct cfg *c)
{
	memset(c, 0, sizeof(*c));
	snprintf(c->origin, sizeof(c->origin), "<defaults>");
	snprintf(c->acq.driver, sizeof(c->acq.driver), "replay");
	c->acq.sample_rate = 51200;
	c->acq.range_v = 5.0;
	c->acq.decoders = 2;
	add_channel(c, "radial", 0, CFG_CHAN_ACCEL, 10.0);
	add_channel(c, "axial", 1, CFG_CHAN_ACCEL, 10.0);
	c->trig.ch = 0;
	c->trig.level = 50.0;
	c->trig.pretrigger = 0.005;
	c->trig.holdoff = 0.1;
	c->an.block = 32768;
	c->an.averages = 0;
	c->an.window = CFG_WIN_EXP;
	c->an.exp_end = 0.01;
	c->an.force_window = 0.005;
	c->an.fmin = 100;
	c->an.fmax = 5000;
	c->an.peak_prominence_db = 6;
	snprintf(c->store.db, sizeof(c->store.db), "impactd.db");
	c->store.keep_records = 1;
	wheel_defaults(&c->wheel);	/* model-notes.md section 1 */
	snprintf(c->daemon.socket, sizeof(c->daemon.socket), "/run/impactd/impactd.sock");
	c->daemon.store_on_term = 1;
	snprintf(c->daemon.http, sizeof(c->daemon.http), "127.0.0.1:8080");
	default_www(c->daemon.www, sizeof(c->daemon.www));
	snprintf(c->daemon.record_dir, sizeof(c->daemon.record_dir), "/var/lib/impactd/recordings");
	c->force_ch = -1;
	return cfg_finish(c);
}

/* ------------------------------------------------------------------------
 * Parsing
 */

struct parse {
	struct cfg *c;
	const char *file;	/* for messages */
	struct cfgfile_reader *rd;	/* the file's lines; NULL for --set */
	int line;		/* line the reader returned last */
	bool own_channels;	/* the file has defined [channel] sections */
	bool failed;
};

static bool parse_double(const char *s, double *out)
{
	char *end;

	errno = 0;
	*out = strtod(s, &end);
	if (end == s || errno == ERANGE || !isfinite(*out))
		return false;
	while (*end == ' ' || *end == '\t')
		end++;
	return *end == '\0';
}

static bool parse_long(const char *s, long *out)
{
	char *end;

	errno = 0;
	*out = strtol(s, &end, 10);
	if (end == s || errno == ERANGE)
		return false;
	while (*end == ' ' || *end == '\t')
		end++;
	return *end == '\0';
}

/* Report a bad entry once; later errors in the same file are not reported. */
static int bad(struct parse *p, const char *sec, const char *key, const char *fmt, ...)
	__attribute__((format(printf, 4, 5)));
static int bad(struct parse *p, const char *sec, const char *key, const char *fmt, ...)
{
	char msg[512];
	va_list ap;

	if (p->failed)
		return 0;
	va_start(ap, fmt);
	vsnprintf(msg, sizeof(msg), fmt, ap);
	va_end(ap);
	if (p->line > 0)
		log_err("%s:%d: [%s] %s: %s", p->file, p->line, sec, key, msg);
	else
		log_err("%s: [%s] %s: %s", p->file, sec, key, msg);
	p->failed = true;
	return 0;
}

static int set_number(struct parse *p, const char *sec, const char *key, const char *value,
		      double *out, bool integer, double lo, double hi, bool lo_open)
{
	double v;
	long l;

	if (integer) {
		if (!parse_long(value, &l))
			return bad(p, sec, key, "'%s' is not a whole number", value);
		v = (double)l;
	} else if (!parse_double(value, &v)) {
		return bad(p, sec, key, "'%s' is not a number", value);
	}
	if (v < lo || (lo_open && v == lo) || v > hi)
		return bad(p, sec, key, "%s is out of range: must be %s %.10g and <= %.10g", value,
			   lo_open ? ">" : ">=", lo, hi);
	*out = v;
	return 1;
}

static int set_scalar(struct parse *p, int ki, const char *value)
{
	const struct key *k = &cfg_keys[ki];
	char *field = (char *)p->c + k->off;
	double v;

	switch (k->type) {
	case K_STR:
		if (strlen(value) >= k->len)
			return bad(p, k->sec, k->name, "value is longer than %zu characters", k->len - 1);
		memcpy(field, value, strlen(value) + 1);
		break;
	case K_DRIVER:
		if (strcmp(value, "replay") != 0 && strcmp(value, "iio") != 0)
			return bad(p, k->sec, k->name, "'%s' is not a driver: use replay or iio", value);
		snprintf(field, k->len, "%s", value);
		break;
	case K_WIN:
		if (strcmp(value, "rect") == 0)
			*(enum cfg_window *)field = CFG_WIN_RECT;
		else if (strcmp(value, "exponential") == 0)
			*(enum cfg_window *)field = CFG_WIN_EXP;
		else
			return bad(p, k->sec, k->name, "'%s' is not a window: use rect or exponential", value);
		break;
	case K_BOOL:
		if (strcmp(value, "on") == 0 || strcmp(value, "yes") == 0 || strcmp(value, "true") == 0)
			*(int *)field = 1;
		else if (strcmp(value, "off") == 0 || strcmp(value, "no") == 0 || strcmp(value, "false") == 0)
			*(int *)field = 0;
		else
			return bad(p, k->sec, k->name, "'%s' is not on or off", value);
		break;
	case K_DBL:
		if (!set_number(p, k->sec, k->name, value, &v, false, k->lo, k->hi, k->lo_open))
			return 0;
		*(double *)field = v;
		break;
	case K_INT:
		if (!set_number(p, k->sec, k->name, value, &v, true, k->lo, k->hi, k->lo_open))
			return 0;
		*(int *)field = (int)v;
		break;
	case K_SIZE:
		if (!set_number(p, k->sec, k->name, value, &v, true, k->lo, k->hi, k->lo_open))
			return 0;
		*(size_t *)field = (size_t)v;
		break;
	}
	p->c->set_line[ki] = p->line > 0 ? p->line : -1;
	return 1;
}

static bool valid_name(const char *s)
{
	if (*s == '\0' || strlen(s) >= CFG_NAME_MAX)
		return false;
	for (; *s; s++)
		if (!((*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z') ||
		      (*s >= '0' && *s <= '9') || *s == '_' || *s == '-'))
			return false;
	return true;
}

static int set_channel(struct parse *p, const char *sec, const char *name, const char *key,
		       const char *value)
{
	struct cfg *c = p->c;
	struct cfg_channel *ch = NULL;
	double v;

	if (!valid_name(name))
		return bad(p, sec, key, "channel name '%s' must be 1-%d letters, digits, '_' or '-'",
			   name, CFG_NAME_MAX - 1);
	if (!p->own_channels) {		/* the file's channels replace the defaults */
		c->nch = 0;
		p->own_channels = true;
	}
	for (size_t j = 0; j < c->nch; j++)
		if (strcmp(c->ch[j].name, name) == 0)
			ch = &c->ch[j];
	if (ch == NULL) {
		if (c->nch == CFG_MAX_CHANNELS)
			return bad(p, sec, key, "more than %d channels", CFG_MAX_CHANNELS);
		ch = &c->ch[c->nch];
		memset(ch, 0, sizeof(*ch));
		snprintf(ch->name, sizeof(ch->name), "%s", name);
		ch->index = -1;
		ch->line = p->line;
		c->nch++;
	}
	if (strcmp(key, "index") == 0) {
		if (!set_number(p, sec, key, value, &v, true, 0, 63, false))
			return 0;
		ch->index = (int)v;
	} else if (strcmp(key, "sensitivity_mv_g") == 0 || strcmp(key, "sensitivity_mv_n") == 0) {
		enum cfg_chan_kind kind = key[15] == 'g' ? CFG_CHAN_ACCEL : CFG_CHAN_FORCE;

		if (ch->sensitivity > 0 && ch->kind != kind)
			return bad(p, sec, key, "a channel has either sensitivity_mv_g or sensitivity_mv_n, not both");
		if (!set_number(p, sec, key, value, &v, false, 0, 1e6, true))
			return 0;
		ch->kind = kind;
		ch->sensitivity = v;
	} else {
		return bad(p, sec, key, "unknown key (channel keys: index, sensitivity_mv_g, sensitivity_mv_n)");
	}
	return 1;
}

static int handler(void *user, const char *sec, const char *key, const char *value)
{
	struct parse *p = user;
	int ki;

	if (p->failed)
		return 1;	/* only the first error is reported */
	if (p->rd)
		value = cfgfile_value(p->rd, value);	/* whole, however long */
	if (strncmp(sec, "channel ", 8) == 0)
		return set_channel(p, sec, sec + 8, key, value);
	ki = cfg_int_key_index(sec, key);
	if (ki < 0) {
		for (size_t i = 0; i < NKEYS; i++)
			if (strcmp(cfg_keys[i].sec, sec) == 0)
				return bad(p, sec, key, "unknown key");
		return bad(p, sec, key, "unknown section [%s]", sec);
	}
	return set_scalar(p, ki, value);
}

/* ini_reader over the checked text, so the handler knows the line. */
static char *reader(char *str, int num, void *stream)
{
	struct parse *p = stream;
	char *r = cfgfile_reader_next(str, num, p->rd);

	p->line = p->rd->line;
	return r;
}

/* Defaults, then the INI text on top (named origin in messages), then validation. */
static int parse_text(struct cfg *c, const char *text, const char *origin)
{
	static struct cfgfile_reader rd;
	struct parse p = { .c = c, .file = origin, .rd = &rd };
	int rc;

	cfg_defaults(c);
	snprintf(c->origin, sizeof(c->origin), "%s", origin);
	if ((rc = cfgfile_check(text, origin)) < 0)
		return rc;
	cfgfile_reader_init(&rd, text);
	rc = ini_parse_stream(reader, &p, handler, &p);
	if (p.failed)
		return -EINVAL;
	if (rc != 0) {
		log_err("%s:%d: syntax error (expected [section] or key = value)", origin, rc);
		return -EINVAL;
	}
	return cfg_finish(c);
}

int cfg_load(struct cfg *c, const char *path)
{
	char *text;
	int rc;

	if ((rc = cfgfile_read(path, &text)) < 0)
		return rc;
	rc = parse_text(c, text, path);
	free(text);
	return rc;
}

int cfg_build(struct cfg *c, const char *path, const char *const *sets, size_t nsets)
{
	int rc = path ? cfg_load(c, path) : cfg_defaults(c);

	for (size_t i = 0; rc == 0 && i < nsets; i++)
		rc = cfg_set(c, sets[i]);
	return rc;
}

int cfg_put_path(char *dst, size_t len, const char *path, const char *what)
{
	if (path[strspn(path, " \t")] == '\0') {
		log_err("%s: must not be empty", what);
		return -EINVAL;
	}
	if (strlen(path) >= len) {
		log_err("%s %s: path too long (at most %zu bytes)", what, path, len - 1);
		return -EINVAL;
	}
	memcpy(dst, path, strlen(path) + 1);
	return 0;
}

int cfg_load_text(struct cfg *c, const char *text, const char *origin)
{
	return parse_text(c, text, origin);
}

int cfg_set(struct cfg *c, const char *assignment)
{
	char sec[128], key[64];
	const char *dot, *eq;
	struct parse p = { .c = c, .file = "--set", .own_channels = true };
	size_t ls, lk;

	eq = strchr(assignment, '=');
	dot = eq ? memrchr(assignment, '.', (size_t)(eq - assignment)) : NULL;
	if (dot == NULL) {
		log_err("--set %s: expected section.key=value", assignment);
		return -EINVAL;
	}
	ls = (size_t)(dot - assignment);
	lk = (size_t)(eq - dot - 1);
	if (ls >= sizeof(sec) || lk >= sizeof(key) || lk == 0) {
		log_err("--set %s: expected section.key=value", assignment);
		return -EINVAL;
	}
	memcpy(sec, assignment, ls);
	sec[ls] = '\0';
	memcpy(key, dot + 1, lk);
	key[lk] = '\0';
	handler(&p, sec, key, eq + 1);
	if (p.failed)
		return -EINVAL;
	return cfg_finish(c);
}

/* ------------------------------------------------------------------------
 * Output
 */

int cfg_format(const struct cfg *c, char *buf, size_t len)
{
	size_t n = 0;
	const char *sec = "";
	char num[32];		/* a number as written: the fewest digits that read back */

#define OUT(...) do { \
		int w_ = snprintf(buf + n, n < len ? len - n : 0, __VA_ARGS__); \
		if (w_ < 0) return -EIO; \
		n += (size_t)w_; \
	} while (0)

	for (size_t i = 0; i < NKEYS; i++) {
		const struct key *k = &cfg_keys[i];
		const char *field = (const char *)c + k->off;

		if (strcmp(sec, k->sec) != 0) {
			if (strcmp(k->sec, "trigger") == 0) {	/* channels go after [acquisition] */
				for (size_t j = 0; j < c->nch; j++)
					OUT("\n[channel %s]\nindex = %d\nsensitivity_mv_%c = %s\n",
					    c->ch[j].name, c->ch[j].index,
					    c->ch[j].kind == CFG_CHAN_FORCE ? 'n' : 'g',
					    text_number(num, sizeof(num), c->ch[j].sensitivity));
			}
			sec = k->sec;
			OUT("%s[%s]\n", n ? "\n" : "", sec);
		}
		switch (k->type) {
		case K_STR:
		case K_DRIVER:
			if (strcmp(k->name, "channel") == 0 && field[0] == '\0')
				OUT("%s = %s\n", k->name, c->ch[c->trig.ch].name);
			else if (field[0] != '\0')
				OUT("%s = %s\n", k->name, field);
			break;
		case K_WIN:
			OUT("%s = %s\n", k->name, cfg_window_name(*(const enum cfg_window *)field));
			break;
		case K_BOOL:
			OUT("%s = %s\n", k->name, *(const int *)field ? "on" : "off");
			break;
		case K_DBL:
			OUT("%s = %s\n", k->name, text_number(num, sizeof(num), *(const double *)field));
			break;
		case K_INT:
			OUT("%s = %d\n", k->name, *(const int *)field);
			break;
		case K_SIZE:
			OUT("%s = %zu\n", k->name, *(const size_t *)field);
			break;
		}
	}
#undef OUT
	if (n >= len)
		return -ENOSPC;
	return (int)n;
}

double cfg_channel_units_per_volt(const struct cfg_channel *ch)
{
	double v_per_unit = ch->sensitivity / 1000.0;	/* V/g or V/N */

	if (ch->kind == CFG_CHAN_ACCEL)
		v_per_unit /= CFG_G0;			/* V/(m/s^2) */
	return 1.0 / v_per_unit;
}

const char *cfg_channel_unit(const struct cfg_channel *ch)
{
	return ch->kind == CFG_CHAN_FORCE ? "N" : "m/s^2";
}

int cfg_find_channel(const struct cfg *c, const char *name)
{
	for (size_t i = 0; i < c->nch; i++)
		if (strcmp(c->ch[i].name, name) == 0)
			return (int)i;
	return -1;
}
