/*
 * cfgfile.c - a configuration file as checked text (see cfgfile.h).
 */
#include "cfgfile.h"
#include "log.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define NAME_MAX_ 128			/* bytes of a section or key name */
#define SECTIONS_MAX 64
#define KEYS_MAX 128			/* keys of one section */
#define HELD '\x01'			/* stands for a value set aside */

int cfgfile_read(const char *path, char **text)
{
	struct stat sb;
	char *buf = NULL;
	ssize_t got = 0;
	int fd, err = 0;

	/* O_NONBLOCK: opening a FIFO must not wait for a writer */
	if ((fd = open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK)) < 0) {
		err = errno;
		log_err("%s: cannot read configuration: %s", path, strerror(err));
		return -err;
	}
	if (fstat(fd, &sb) != 0) {
		err = errno;
		log_err("%s: cannot read configuration: %s", path, strerror(err));
	} else if (S_ISDIR(sb.st_mode)) {
		log_err("%s: is a directory, not a configuration file", path);
		err = EISDIR;
	} else if (!S_ISREG(sb.st_mode)) {
		log_err("%s: not a regular file (a configuration is a text file)", path);
		err = EINVAL;
	} else if (sb.st_size > CFGFILE_MAX) {
		log_err("%s: %lld bytes: a configuration file is at most %d bytes", path,
			(long long)sb.st_size, CFGFILE_MAX);
		err = EINVAL;
	} else if ((buf = malloc((size_t)sb.st_size + 1)) == NULL) {
		err = ENOMEM;
	} else {
		/* a file that grows while it is read is cut at the size fstat saw */
		while (got < sb.st_size) {
			ssize_t n = read(fd, buf + got, (size_t)(sb.st_size - got));

			if (n < 0 && errno == EINTR)
				continue;
			if (n <= 0)
				break;
			got += n;
		}
		buf[got] = '\0';
		if (memchr(buf, '\0', (size_t)got) != NULL) {
			log_err("%s: holds a NUL byte: not a text file", path);
			err = EINVAL;
		}
	}
	close(fd);
	if (err) {
		free(buf);
		return -err;
	}
	*text = buf;
	return 0;
}

/* ---- the check ---------------------------------------------------------- */

struct seen {
	char name[NAME_MAX_];
	int line;
};

/* The name of a [section] line at p (after its '['), into name; -1 if too long. */
static int section_name(const char *p, size_t len, char *name)
{
	const char *end = memchr(p, ']', len);
	size_t n = end ? (size_t)(end - p) : len;

	if (n >= NAME_MAX_)
		return -1;
	memcpy(name, p, n);
	name[n] = '\0';
	return 0;
}

/* The key of a key line at p [len] (up to '=' or ':', trimmed), into name; -1 if too long. */
static int key_name(const char *p, size_t len, char *name)
{
	size_t n = strcspn(p, "=:\n");

	if (n > len)
		n = len;
	while (n > 0 && (p[n - 1] == ' ' || p[n - 1] == '\t'))
		n--;
	if (n >= NAME_MAX_)
		return -1;
	memcpy(name, p, n);
	name[n] = '\0';
	return 0;
}

/* name in list [n]: its index, or -1 */
static int find(const struct seen *list, int n, const char *name)
{
	for (int i = 0; i < n; i++)
		if (strcmp(list[i].name, name) == 0)
			return i;
	return -1;
}

/* One line's check; sec, keys: what the lines before it opened. 0 or -EINVAL (logged). */
struct scan {
	const char *origin;
	int line;
	struct seen sec[SECTIONS_MAX], key[KEYS_MAX];
	int nsec, nkey;
};

static int check_line(struct scan *s, const char *line, size_t len)
{
	const char *p = line;
	char name[NAME_MAX_];
	int i;

	if (len > CFGFILE_LINE_MAX) {
		log_err("%s:%d: line longer than %d bytes", s->origin, s->line, CFGFILE_LINE_MAX);
		return -EINVAL;
	}
	while (p < line + len && (*p == ' ' || *p == '\t'))
		p++;
	if (p == line + len || *p == ';' || *p == '#' || *p == '\r')
		return 0;		/* blank, or a comment */
	if (p > line) {
		log_err("%s:%d: an indented line (libinih would take it as more of the value above): "
			"remove the indentation", s->origin, s->line);
		return -EINVAL;
	}
	if (*p == '[') {
		if (section_name(p + 1, len - 1, name) < 0) {
			log_err("%s:%d: a section name is at most %d bytes", s->origin, s->line, NAME_MAX_ - 1);
			return -EINVAL;
		}
		if ((i = find(s->sec, s->nsec, name)) >= 0) {
			log_err("%s:%d: [%s] again (it was opened at line %d): each section once",
				s->origin, s->line, name, s->sec[i].line);
			return -EINVAL;
		}
		if (s->nsec == SECTIONS_MAX) {
			log_err("%s:%d: more than %d sections", s->origin, s->line, SECTIONS_MAX);
			return -EINVAL;
		}
		snprintf(s->sec[s->nsec].name, NAME_MAX_, "%s", name);
		s->sec[s->nsec++].line = s->line;
		s->nkey = 0;
		return 0;
	}
	if (key_name(p, len, name) < 0) {
		log_err("%s:%d: a key is at most %d bytes", s->origin, s->line, NAME_MAX_ - 1);
		return -EINVAL;
	}
	if ((i = find(s->key, s->nkey, name)) >= 0) {
		log_err("%s:%d: [%s] %s: set again (first at line %d): each key once", s->origin,
			s->line, s->nsec ? s->sec[s->nsec - 1].name : "", name, s->key[i].line);
		return -EINVAL;
	}
	if (s->nkey == KEYS_MAX) {
		log_err("%s:%d: more than %d keys in one section", s->origin, s->line, KEYS_MAX);
		return -EINVAL;
	}
	snprintf(s->key[s->nkey].name, NAME_MAX_, "%s", name);
	s->key[s->nkey++].line = s->line;
	return 0;
}

int cfgfile_check(const char *text, const char *origin)
{
	static struct scan s;
	const char *p = text;
	int rc;

	memset(&s, 0, sizeof(s));
	s.origin = origin;
	while (*p) {
		const char *end = strchr(p, '\n');
		size_t len = end ? (size_t)(end - p) : strlen(p);

		s.line++;
		if ((rc = check_line(&s, p, len)) < 0)
			return rc;
		p += len + (end != NULL);
	}
	return 0;
}

/* ---- the reader --------------------------------------------------------- */

void cfgfile_reader_init(struct cfgfile_reader *r, const char *text)
{
	memset(r, 0, sizeof(*r));
	r->pos = text;
}

/* The value of a key line [len] after its delimiter, trimmed, without an inline comment. */
static void hold_value(struct cfgfile_reader *r, const char *v, size_t len)
{
	size_t n = 0;

	while (len > 0 && (*v == ' ' || *v == '\t'))
		v++, len--;
	for (size_t i = 0; i < len; i++) {	/* libinih: ';' after white space starts a comment */
		if (v[i] == ';' && i > 0 && (v[i - 1] == ' ' || v[i - 1] == '\t'))
			break;
		r->value[n++] = v[i];
	}
	while (n > 0 && (r->value[n - 1] == ' ' || r->value[n - 1] == '\t' || r->value[n - 1] == '\r'))
		n--;
	r->value[n] = '\0';
	r->held = true;
}

char *cfgfile_reader_next(char *str, int num, void *stream)
{
	struct cfgfile_reader *r = stream;
	const char *p = r->pos, *end;
	size_t len, klen;

	if (*p == '\0' || num < 8)
		return NULL;
	end = strchr(p, '\n');
	len = end ? (size_t)(end - p) : strlen(p);
	r->pos = p + len + (end != NULL);
	r->line++;
	r->held = false;
	if (len + 2 <= (size_t)num) {		/* as it is, newline included */
		memcpy(str, p, len);
		str[len] = '\n';
		str[len + 1] = '\0';
		return str;
	}
	/*
	 * Longer than libinih's buffer (cfgfile_check allowed it): a comment
	 * becomes blank; a key line keeps its key, and its value is set aside.
	 */
	klen = strcspn(p, "=:;#\n");
	if (klen >= len || p[klen] == ';' || p[klen] == '#' || klen + 8 > (size_t)num) {
		snprintf(str, (size_t)num, "\n");
		return str;
	}
	hold_value(r, p + klen + 1, len - klen - 1);
	snprintf(str, (size_t)num, "%.*s= %c\n", (int)klen, p, HELD);
	return str;
}

const char *cfgfile_value(const struct cfgfile_reader *r, const char *value)
{
	return r->held && value[0] == HELD && value[1] == '\0' ? r->value : value;
}
