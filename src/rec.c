/*
 * rec.c - raw session recordings as 24-bit FLAC (see rec.h).
 *
 * The file is written as PATH.part and renamed to PATH when it is finished,
 * so a recording under its name is always complete.
 */
#include "rec.h"
#include "cfg.h"
#include "drv.h"
#include "log.h"
#include "version.h"

#include <errno.h>
#include <math.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define REC_MAGIC "impactd-recording 1"
#define REC_COUNT_MAX 8388607
#define REC_COUNT_MIN (-8388608)

_Static_assert(REC_MAX_CHANNELS == CFG_MAX_CHANNELS, "one channel limit");

struct rec {
	SNDFILE *sf;
	size_t nch;
	char path[CFG_PATH_MAX], part[CFG_PATH_MAX + 8];
	int32_t *buf;		/* [REC_MAX_FRAMES * nch] counts << 8, as libsndfile wants */
	uint64_t frames;
	int err;		/* first write error, 0 = none */
	bool clipped;
};

int rec_open(struct rec **out, const char *path, const struct cfg *c, const struct drv *d,
	     const char *title)
{
	SF_INFO info = { .samplerate = (int)lround(drv_get_rate(d)), .channels = (int)c->nch,
			 .format = SF_FORMAT_FLAC | SF_FORMAT_PCM_24 };
	char meta[REC_MAX_CHANNELS * 200 + 64], date[32], software[64];
	size_t len;
	struct rec *w;
	time_t now = time(NULL);
	struct tm tm;
	int rc;

	if (strlen(path) >= CFG_PATH_MAX) {
		log_err("%s: recording path too long", path);
		return -ENAMETOOLONG;
	}
	len = (size_t)snprintf(meta, sizeof(meta), "%s\n", REC_MAGIC);
	for (size_t i = 0; i < c->nch; i++) {
		double vpc, offset;

		if ((rc = drv_get_scale(d, i, &vpc, &offset)) < 0) {
			log_err("%s: driver '%s' delivers no raw counts: nothing to record",
				path, c->acq.driver);
			return rc;
		}
		len += (size_t)snprintf(meta + len, sizeof(meta) - len,
					"channel %s index=%d kind=%s sensitivity=%.17g vpc=%.17g offset=%.17g\n",
					c->ch[i].name, c->ch[i].index,
					c->ch[i].kind == CFG_CHAN_FORCE ? "force" : "acceleration",
					c->ch[i].sensitivity, vpc, offset);
	}
	if ((w = calloc(1, sizeof(*w))) == NULL)
		return -ENOMEM;
	w->nch = c->nch;
	snprintf(w->path, sizeof(w->path), "%s", path);
	snprintf(w->part, sizeof(w->part), "%s.part", path);
	if ((w->buf = malloc(sizeof(int32_t) * REC_MAX_FRAMES * w->nch)) == NULL) {
		free(w);
		return -ENOMEM;
	}
	if ((w->sf = sf_open(w->part, SFM_WRITE, &info)) == NULL) {
		log_err("%s: cannot create the recording: %s", w->part, sf_strerror(NULL));
		free(w->buf);
		free(w);
		return -EIO;
	}
	gmtime_r(&now, &tm);
	strftime(date, sizeof(date), "%Y-%m-%dT%H:%M:%SZ", &tm);
	snprintf(software, sizeof(software), "impactd %s", version_number);
	if (sf_set_string(w->sf, SF_STR_COMMENT, meta) != 0 ||
	    sf_set_string(w->sf, SF_STR_SOFTWARE, software) != 0 ||
	    sf_set_string(w->sf, SF_STR_DATE, date) != 0 ||
	    (title && title[0] && sf_set_string(w->sf, SF_STR_TITLE, title) != 0)) {
		log_err("%s: cannot write the recording's metadata: %s", w->part, sf_strerror(w->sf));
		rec_close(w, false);
		return -EIO;
	}
	*out = w;
	return 0;
}

int rec_write(struct rec *w, const int32_t *counts, size_t n)
{
	size_t m = n * w->nch;

	if (w->err)
		return w->err;
	if (n > REC_MAX_FRAMES)
		return -EINVAL;
	for (size_t i = 0; i < m; i++) {
		int32_t v = counts[i];

		if (v > REC_COUNT_MAX || v < REC_COUNT_MIN) {
			if (!w->clipped)
				log_err("%s: a count (%ld) does not fit 24 bits: clipped",
					w->path, (long)v);
			w->clipped = true;
			v = v > 0 ? REC_COUNT_MAX : REC_COUNT_MIN;
		}
		w->buf[i] = (int32_t)((uint32_t)v << 8);
	}
	if (sf_writef_int(w->sf, w->buf, (sf_count_t)n) != (sf_count_t)n) {
		log_err("%s: cannot write the recording: %s", w->part, sf_strerror(w->sf));
		w->err = -EIO;
		return w->err;
	}
	w->frames += n;
	return 0;
}

int rec_close(struct rec *w, bool keep)
{
	int rc = 0;

	if (w == NULL)
		return 0;
	if (sf_close(w->sf) != 0 && keep) {
		log_err("%s: cannot finish the recording", w->part);
		rc = -EIO;
	}
	if (keep && rc == 0 && w->err == 0 && rename(w->part, w->path) != 0) {
		rc = -errno;
		log_err("%s: cannot rename to %s: %s", w->part, w->path, strerror(errno));
	}
	if (!keep || rc < 0 || w->err)
		remove(w->part);
	if (rc == 0)
		rc = keep ? w->err : 0;
	free(w->buf);
	free(w);
	return rc;
}

const char *rec_get_path(const struct rec *w)
{
	return w->path;
}

uint64_t rec_get_frames(const struct rec *w)
{
	return w->frames;
}

/* One "key=value" of a channel line into *v; false when absent or not a number. */
static bool key_num(const char *line, const char *key, double *v)
{
	char pat[32];
	const char *p;
	char *end;

	snprintf(pat, sizeof(pat), " %s=", key);
	if ((p = strstr(line, pat)) == NULL)
		return false;
	p += strlen(pat);
	*v = strtod(p, &end);
	return end != p && (*end == ' ' || *end == '\0') && isfinite(*v);
}

int rec_parse(const char *text, const char *path, struct rec_info *out)
{
	const char *p;
	int lineno = 1;

	memset(out, 0, sizeof(*out));
	if (text == NULL || strncmp(text, REC_MAGIC "\n", sizeof(REC_MAGIC)) != 0)
		return 0;
	for (p = text + sizeof(REC_MAGIC); *p; lineno++) {
		char line[512];
		size_t n = strcspn(p, "\n");
		struct rec_channel *ch = &out->ch[out->nch];
		double index;
		int used = 0;

		if (n >= sizeof(line)) {
			log_err("%s: recording metadata, line %d: too long", path, lineno + 1);
			return -EINVAL;
		}
		memcpy(line, p, n);
		line[n] = '\0';
		p += n + (p[n] == '\n');
		if (n == 0)
			continue;
		if (out->nch == REC_MAX_CHANNELS ||
		    sscanf(line, "channel %31s %n", ch->name, &used) != 1 || used == 0 ||
		    !key_num(line, "index", &index) || !key_num(line, "sensitivity", &ch->sensitivity) ||
		    !key_num(line, "vpc", &ch->vpc) || !key_num(line, "offset", &ch->offset) ||
		    (strstr(line, " kind=force") == NULL && strstr(line, " kind=acceleration") == NULL) ||
		    ch->vpc <= 0 || index < 0 || index != floor(index)) {
			log_err("%s: recording metadata, line %d: not 'channel NAME index=N kind=K "
				"sensitivity=S vpc=V offset=O': %s", path, lineno + 1, line);
			return -EINVAL;
		}
		ch->force = strstr(line, " kind=force") != NULL;
		ch->index = (int)index;
		out->nch++;
	}
	if (out->nch == 0) {
		log_err("%s: recording metadata names no channel", path);
		return -EINVAL;
	}
	return 1;
}
