/*
 * drv_replay.c - replay of a recorded file through libsndfile.
 *
 * Reads any format libsndfile reads (WAV, W64, RF64, FLAC, ...) in chunks,
 * never the whole file, and converts each sample to physical units:
 * PCM full scale +-1.0 is +-range_v volts, a float file holds volts, then
 * volts / sensitivity, as one float multiply by range_v * units per volt.
 * The iio driver converts counts the same way (the count as a fraction of
 * range_v, then that multiply), so a 24-bit file and a device streaming its
 * counts at a scale of range_v / 2^23 V give the same frames bit for bit. It checks the channel count and the sample rate
 * against the configuration, and refuses NaN/Inf samples and files that end
 * early, naming the file and the frame.
 */
#include "drv_replay_int.h"
#include "drv.h"
#include "cfg.h"
#include "log.h"
#include "rec.h"

#include <errno.h>
#include <math.h>
#include <sndfile.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <sys/stat.h>
#include <fcntl.h>
#include <time.h>

/* Does a configured channel (of nch) read file column k? */
static bool used(const struct replay *r, size_t nch, size_t k)
{
	for (size_t i = 0; i < nch; i++)
		if ((size_t)r->col[i] == k)
			return true;
	return false;
}

/*
 * The file's columns no channel reads: said, by number, since a hammer's
 * column analysed as nothing (or a channel left out) changes the result.
 */
static void unused_columns(const struct replay *r, const struct cfg *c)
{
	char list[256] = "";
	size_t n = 0, len = 0;

	for (size_t k = 0; k < r->nfile; k++)
		if (!used(r, c->nch, k) && len < sizeof(list) - 16) {
			len += (size_t)snprintf(list + len, sizeof(list) - len, "%s%zu", n ? ", " : "", k);
			n++;
		}
	if (n)
		log_warn("%s: %zu of its %zu columns (index %s) %s in no [channel] section: not "
			 "analysed (a hammer's column needs a [channel] with sensitivity_mv_n)",
			 c->acq.file, n, r->nfile, list, n == 1 ? "is" : "are");
}

/*
 * The file column of each configured channel: [channel] index, or, in an
 * impactd recording, the recorded channel of the same name, whose count
 * conversion then replaces range_v. 0 or -EINVAL (logged).
 */
static int map_channels(struct replay *r, const struct cfg *c)
{
	struct rec_info ri;
	int maxcol = 0, rc;

	rc = rec_parse(sf_get_string(r->sf, SF_STR_COMMENT), c->acq.file, &ri);
	if (rc < 0)
		return rc;
	if (rc == 1) {
		if (ri.nch != r->nfile || (r->info.format & SF_FORMAT_SUBMASK) != SF_FORMAT_PCM_24) {
			log_err("%s: an impactd recording of %zu channels must hold %zu 24-bit columns",
				c->acq.file, ri.nch, ri.nch);
			return -EINVAL;
		}
		r->counts = true;
		for (size_t i = 0; i < c->nch; i++) {
			size_t k = 0;

			while (k < ri.nch && strcmp(ri.ch[k].name, c->ch[i].name) != 0)
				k++;
			if (k == ri.nch) {
				log_err("%s: [channel %s] is not in this recording", c->acq.file,
					c->ch[i].name);
				return -EINVAL;
			}
			if (ri.ch[k].force != (c->ch[i].kind == CFG_CHAN_FORCE)) {
				log_err("%s: [channel %s] was recorded as %s", c->acq.file, c->ch[i].name,
					ri.ch[k].force ? "force" : "acceleration");
				return -EINVAL;
			}
			if (ri.ch[k].sensitivity != c->ch[i].sensitivity)
				log_warn("%s: [channel %s] sensitivity %g differs from the recorded %g: "
					 "the configuration's is applied", c->acq.file, c->ch[i].name,
					 c->ch[i].sensitivity, ri.ch[k].sensitivity);
			r->col[i] = (int)k;
			r->vpc[i] = ri.ch[k].vpc;
			r->offset[i] = ri.ch[k].offset;
		}
		for (size_t k = 0; k < ri.nch; k++)
			if (!used(r, c->nch, k))
				log_warn("%s: recorded channel '%s' (column %zu) is not in the configuration:"
					 " not analysed", c->acq.file, ri.ch[k].name, k);
		return 0;
	}
	for (size_t i = 0; i < c->nch; i++) {
		r->col[i] = c->ch[i].index;
		if (c->ch[i].index > maxcol)
			maxcol = c->ch[i].index;
	}
	if ((size_t)maxcol >= r->nfile) {
		for (size_t i = 0; i < c->nch; i++)
			if (c->ch[i].index == maxcol)
				log_err("%s: has %zu channel%s, but [channel %s] index = %d needs %d",
					c->acq.file, r->nfile, r->nfile == 1 ? "" : "s",
					c->ch[i].name, maxcol, maxcol + 1);
		return -EINVAL;
	}
	unused_columns(r, c);
	return 0;
}

/*
 * A recording is a regular file: it is decoded and hashed, two reads that
 * a FIFO or a device cannot give (the second would wait forever). Opened
 * and checked without blocking: the open fd, or -ENOENT/-EINVAL (logged).
 */
static int regular_file(const char *path)
{
	struct stat sb;
	int fd = open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK), err;

	if (fd < 0) {
		err = errno;
		log_err("%s: cannot open: %s", path, strerror(err));
		return err == ENOENT ? -ENOENT : -EINVAL;
	}
	err = fstat(fd, &sb) != 0 ? errno : 0;
	if (err || !S_ISREG(sb.st_mode)) {
		close(fd);
		log_err("%s: %s", path, err ? strerror(err) : S_ISDIR(sb.st_mode) ? "is a directory, "
			"not a recording" : "not a regular file (a recording is read twice: decoded and "
			"hashed)");
		return -EINVAL;
	}
	fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) & ~O_NONBLOCK);
	return fd;
}

/*
 * The counts behind the values, when the file has them: an impactd
 * recording's own conversion, or a PCM file's full scale (libsndfile's
 * float is the count over 2^(bits - 1), exactly).
 */
static void set_conversion(struct drv *d, const struct replay *r, int sub)
{
	int bits = sub == SF_FORMAT_PCM_24 ? 24 : sub == SF_FORMAT_PCM_16 ? 16 :
		   sub == SF_FORMAT_PCM_S8 || sub == SF_FORMAT_PCM_U8 ? 8 : 0;

	d->has_conv = r->counts || bits > 0;
	for (size_t c = 0; c < d->nch && d->has_conv; c++)
		d->conv[c] = r->counts ? (struct drv_conversion){ r->offset[c], r->vpc[c], r->range,
								 r->gainf[c] }
			   : (struct drv_conversion){ 0, ldexp(1.0, 1 - bits), 1.0, r->gainf[c] };
}

/* Bytes of one sample of libsndfile subformat sub, or 0 when it is not fixed. */
static int sample_bytes(int sub)
{
	switch (sub) {
	case SF_FORMAT_PCM_S8: case SF_FORMAT_PCM_U8: return 1;
	case SF_FORMAT_PCM_16: return 2;
	case SF_FORMAT_PCM_24: return 3;
	case SF_FORMAT_PCM_32: case SF_FORMAT_FLOAT: return 4;
	case SF_FORMAT_DOUBLE: return 8;
	default: return 0;
	}
}

/*
 * A file shorter than its header says. libsndfile shortens the data to
 * what is there and says so in its log: a WAV or W64 names its data
 * chunk's declared size ("data : BYTES"), and any chunk that runs past the
 * end is "NAME : DECLARED (should be FOUND)". Truncated: the data chunk
 * declares more frames than the file holds, or, without a data chunk, any
 * chunk runs past the end. Returns 0, or -EINVAL (logged).
 */
static int truncated(struct replay *r, const char *path)
{
	char log[16384];
	long long declared = -1, n, m;
	int bpf = sample_bytes(r->info.format & SF_FORMAT_SUBMASK) * r->info.channels;
	bool w64 = (r->info.format & SF_FORMAT_TYPEMASK) == SF_FORMAT_W64, past_end = false;

	sf_command(r->sf, SFC_GET_LOG_INFO, log, sizeof(log));
	for (const char *p = log; *p; p = strchr(p, '\n') ? strchr(p, '\n') + 1 : p + strlen(p)) {
		const char *colon = strchr(p, ':'), *eol = strchr(p, '\n'), *sb = strstr(p, "(should be ");

		if (colon == NULL || (eol && colon > eol) || sscanf(colon + 1, "%lld", &n) != 1)
			continue;
		if (strncmp(p, "data :", 6) == 0 && bpf > 0)	/* W64 counts its 24-byte header in */
			declared = (n - (w64 ? 24 : 0)) / bpf;
		if (sb && (eol == NULL || sb < eol) && sscanf(sb + 11, "%lld", &m) == 1 && n > m)
			past_end = true;
	}
	if (declared > (long long)r->info.frames) {
		log_err("%s: truncated: the header declares %lld frames, the file holds %lld", path,
			declared, (long long)r->info.frames);
		return -EINVAL;
	}
	if (declared < 0 && past_end) {
		log_err("%s: truncated: the header declares more data than the file holds "
			"(%lld frames are there)", path, (long long)r->info.frames);
		return -EINVAL;
	}
	return 0;
}

static int replay_open(struct drv *d, const struct cfg *c)
{
	struct replay *r;
	int sub, rc, fd;
	double volts_per_unit;

	if (c->acq.file[0] == '\0') {
		log_err("driver 'replay': no file to replay ([acquisition] file or --replay FILE)");
		return -EINVAL;
	}
	snprintf(d->source, sizeof(d->source), "%s", c->acq.file);
	if ((fd = regular_file(c->acq.file)) < 0)
		return fd;
	r = calloc(1, sizeof(*r));
	if (r == NULL) {
		close(fd);
		return -ENOMEM;
	}
	r->path = d->source;
	r->nch = c->nch;
	r->decoders = c->acq.decoders;
	/* one open file: what is decoded is what is hashed (drv_get_fd) */
	r->sf = sf_open_fd(fd, SFM_READ, &r->info, SF_FALSE);
	if (r->sf == NULL) {
		log_err("%s: not a recording libsndfile can read: %s", c->acq.file, sf_strerror(NULL));
		close(fd);
		free(r);
		return -EINVAL;
	}
	d->fd = fd;
	r->nfile = (size_t)r->info.channels;
	if ((rc = truncated(r, c->acq.file)) < 0 || (rc = map_channels(r, c)) < 0)
		goto fail;
	if (fabs((double)r->info.samplerate - c->acq.sample_rate) > 1e-6 * c->acq.sample_rate) {
		log_err("%s: sample rate is %d Hz, but [acquisition] sample_rate = %g Hz",
			c->acq.file, r->info.samplerate, c->acq.sample_rate);
		goto fail;
	}
	if (r->info.frames <= 0) {
		log_err("%s: holds no samples", c->acq.file);
		goto fail;
	}
	sub = r->info.format & SF_FORMAT_SUBMASK;
	r->is_float = sub == SF_FORMAT_FLOAT || sub == SF_FORMAT_DOUBLE;
	volts_per_unit = r->is_float ? 1.0 : c->acq.range_v;
	for (size_t i = 0; i < c->nch; i++)
		snprintf(r->name[i], sizeof(r->name[i]), "%s", c->ch[i].name);
	r->range = c->acq.range_v;
	r->identity = r->nfile == c->nch;
	for (size_t i = 0; i < c->nch; i++) {
		r->gainf[i] = (float)(volts_per_unit * cfg_channel_units_per_volt(&c->ch[i]));
		r->identity &= r->col[i] == (int)i;
	}
	set_conversion(d, r, sub);
	r->buf = malloc(sizeof(float) * REPLAY_CHUNK * r->nfile);
	if (r->buf == NULL)
		goto fail;
	d->rate = r->info.samplerate;
	d->length = r->info.frames;
	d->priv = r;
	return 0;
fail:
	sf_close(r->sf);
	close(d->fd);
	d->fd = -1;
	free(r->buf);
	free(r);
	return -EINVAL;
}

/*
 * out[i][c] = buf[i][col[c]] * g[c] for n frames of nch channels, and,
 * with check set, whether every sample was finite (NaN and infinity have an
 * exponent of all ones: tested on the bits, so the loop vectorises). PCM
 * decodes to finite values only, so only float files are checked. The
 * common layouts, file columns in configured order with 2, 3 or 4
 * channels, get loops with a constant channel count.
 */
static inline bool replay_convert_n(const float *restrict in, float *restrict out, size_t n,
				    size_t nch, size_t nfile, const int *col, const float *g,
				    bool identity, bool check)
{
	uint32_t bad = 0;

	for (size_t i = 0; i < n; i++)
		for (size_t c = 0; c < nch; c++) {
			float x = in[i * nfile + (identity ? c : (size_t)col[c])];

			if (check) {
				uint32_t b;

				memcpy(&b, &x, sizeof(b));
				bad |= (~b & 0x7f800000u) == 0;
			}
			out[i * nch + c] = x * g[c];
		}
	return bad == 0;
}

bool replay_convert(const struct replay *r, const float *in, float *out, size_t n, size_t nch)
{
	bool chk = r->is_float;

	if (r->counts) {	/* exactly as the iio driver converts what it recorded */
		for (size_t i = 0; i < n; i++)
			for (size_t c = 0; c < nch; c++) {
				double count = (double)in[i * r->nfile + (size_t)r->col[c]] * 8388608.0;

				out[i * nch + c] = (float)((count + r->offset[c]) * r->vpc[c] / r->range) *
						   r->gainf[c];
			}
		return true;
	}

	if (r->identity && nch == 2)
		return chk ? replay_convert_n(in, out, n, 2, 2, r->col, r->gainf, true, true)
			   : replay_convert_n(in, out, n, 2, 2, r->col, r->gainf, true, false);
	if (r->identity && nch == 3)
		return chk ? replay_convert_n(in, out, n, 3, 3, r->col, r->gainf, true, true)
			   : replay_convert_n(in, out, n, 3, 3, r->col, r->gainf, true, false);
	if (r->identity && nch == 4)
		return chk ? replay_convert_n(in, out, n, 4, 4, r->col, r->gainf, true, true)
			   : replay_convert_n(in, out, n, 4, 4, r->col, r->gainf, true, false);
	return replay_convert_n(in, out, n, nch, r->nfile, r->col, r->gainf, false, chk);
}

static int replay_start(struct drv *d)
{
	struct replay *r = d->priv;

	clock_gettime(CLOCK_MONOTONIC, &r->t0);
	/* as fast as it goes: two decoders, when the file is long enough to split */
	if (!d->realtime && r->decoders > 1 && r->info.frames > 2 * replay_split_chunk(r))
		return replay_split_create(&r->split, r, d->fd);
	return 0;
}

/* Sleep until frame `pos` is due, so replay behaves like a live device. */
static void replay_pace(const struct drv *d, const struct replay *r, sf_count_t pos)
{
	double due = (double)pos / d->rate;
	struct timespec t = r->t0;

	t.tv_sec += (time_t)due;
	t.tv_nsec += (long)((due - floor(due)) * 1e9);
	if (t.tv_nsec >= 1000000000L) {
		t.tv_sec++;
		t.tv_nsec -= 1000000000L;
	}
	while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, NULL) == EINTR)
		;
}

ssize_t replay_decode(const struct replay *r, SNDFILE *sf, float *raw, float *out, sf_count_t pos,
		      sf_count_t want, char *err, size_t errlen)
{
	sf_count_t got = sf_readf_float(sf, raw, want);

	if (got <= 0 || sf_error(sf) != SF_ERR_NO_ERROR) {
		snprintf(err, errlen, "%s: truncated or unreadable at frame %lld of %lld: %s", r->path,
			 (long long)pos, (long long)r->info.frames,
			 sf_error(sf) ? sf_strerror(sf) : "file ends early");
		return -EIO;
	}
	if (!replay_convert(r, raw, out, (size_t)got, r->nch)) {
		for (size_t k = 0; k < (size_t)got * r->nch; k++)
			if (!isfinite(out[k])) {	/* x * gain keeps NaN and infinity */
				snprintf(err, errlen, "%s: frame %lld, channel '%s': sample is %s", r->path,
					 (long long)(pos + (sf_count_t)(k / r->nch)), r->name[k % r->nch],
					 isnan(out[k]) ? "NaN" : "infinite, or beyond a float's range "
					 "(|x| > 3.4e38) in physical units");
				break;
			}
		return -EINVAL;
	}
	return (ssize_t)got;
}

static ssize_t replay_read(struct drv *d, float *frames, size_t max_frames)
{
	struct replay *r = d->priv;
	sf_count_t want = max_frames < REPLAY_CHUNK ? (sf_count_t)max_frames : REPLAY_CHUNK;
	char err[1400];
	ssize_t got;

	if (r->split)
		return replay_split_read(r, frames, max_frames);
	if (r->pos >= r->info.frames)
		return -ENODATA;
	if (d->realtime) {
		/* a device's refill, once its last frame is due */
		if (want > DRV_REFILL_FRAMES)
			want = DRV_REFILL_FRAMES;
		if (want > r->info.frames - r->pos)
			want = r->info.frames - r->pos;
		replay_pace(d, r, r->pos + want);
	}
	/* into a buffer that stays in cache */
	if ((got = replay_decode(r, r->sf, r->buf, frames, r->pos, want, err, sizeof(err))) < 0) {
		log_err("%s", err);
		return got;
	}
	r->pos += got;
	return got;
}

static int replay_stop(struct drv *d)
{
	(void)d;
	return 0;
}

static void replay_close(struct drv *d)
{
	struct replay *r = d->priv;

	if (r == NULL)
		return;
	replay_split_destroy(r->split);	/* its threads first: one of them reads r->sf */
	sf_close(r->sf);
	if (d->fd >= 0)
		close(d->fd);
	d->fd = -1;
	free(r->buf);
	free(r);
	d->priv = NULL;
}

const struct drv_ops drv_replay_ops = {
	.name = "replay",
	.open = replay_open,
	.start = replay_start,
	.read = replay_read,
	.stop = replay_stop,
	.close = replay_close,
};
