/*
 * drv_replay_int.h - what the replay driver's two files share, and nothing
 * else includes: the driver's state, its decode-and-convert step, and the
 * split decoder.
 *
 * drv_replay.c opens a file, checks it and decodes it in order;
 * drv_replay_split.c decodes it on two threads at once, in alternating
 * chunks, and hands the frames over in stream order, so the frames are the
 * same bit for bit and only the wall time changes.
 */
#ifndef IMPACTD_DRV_REPLAY_INT_H
#define IMPACTD_DRV_REPLAY_INT_H

#include <sndfile.h>
#include <stdbool.h>
#include <stddef.h>
#include <sys/types.h>
#include <time.h>

#define REPLAY_CHUNK 4096	/* frames per libsndfile read */
#define REPLAY_SPLIT_BYTES (1 << 19)	/* converted frames in one split chunk */

struct replay_split;

struct replay {
	SNDFILE *sf;
	SF_INFO info;
	const char *path;		/* the file, for messages (the drv's source) */
	size_t nch;			/* configured channels */
	size_t nfile;			/* channels in the file */
	int col[64];			/* file column of each configured channel */
	double range;			/* [V] of a sample of 1.0 (an impactd recording: range_v) */
	float gainf[64];		/* sample -> physical unit, per configured channel */
	bool identity;			/* file columns are the configured channels, in order */
	bool is_float;			/* float or double samples: may hold NaN or infinity */
	bool counts;			/* an impactd recording: per-channel count conversion */
	double vpc[64], offset[64];	/* with counts: volts = (count + offset) * vpc */
	char name[64][32];		/* configured channel names, for messages */
	float *buf;			/* [REPLAY_CHUNK * nfile] */
	sf_count_t pos;			/* frames delivered so far */
	struct timespec t0;		/* realtime pacing origin */
	int decoders;			/* [acquisition] decoders */
	struct replay_split *split;	/* the split decoder, or NULL */
};

/* raw [n][nfile] file samples to out [n][nch] values; false if one is not finite. */
bool replay_convert(const struct replay *r, const float *in, float *out, size_t n, size_t nch);
/*
 * Read up to want frames at pos from sf (r's file, or another handle on
 * it) through raw [REPLAY_CHUNK * nfile] into out [want * nch]: want <=
 * REPLAY_CHUNK. Returns the frames, or -EIO (truncated) / -EINVAL (a NaN)
 * with the message in err [errlen], not logged. Any thread, on its own sf.
 */
ssize_t replay_decode(const struct replay *r, SNDFILE *sf, float *raw, float *out, sf_count_t pos,
		      sf_count_t want, char *err, size_t errlen);

/* Frames in one split chunk of r's file. */
sf_count_t replay_split_chunk(const struct replay *r);
/*
 * Start two decoders on r's file: one with r->sf, one with a handle of
 * its own on the file open as fd (borrowed). 0 or a negative errno
 * (logged). Acquisition thread (drv_start).
 */
int replay_split_create(struct replay_split **out, struct replay *r, int fd);
/*
 * The next frames in stream order, as replay_read returns them; at the
 * end the decoders are joined and their buffers freed (r->split NULL).
 * Acquisition thread.
 */
ssize_t replay_split_read(struct replay *r, float *frames, size_t max_frames);
/* Stop and join the decoders; NULL is a no-op. The thread that closes the driver. */
void replay_split_destroy(struct replay_split *s);

#endif
