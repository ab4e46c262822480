/*
 * outfile.c - a file written whole or not at all (see outfile.h).
 */
#include "outfile.h"
#include "log.h"

#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int outfile_open(struct outfile *o, const char *path, const char *suffix)
{
	char dir[1024];
	struct stat sb;
	mode_t mask;
	int fd, err;

	memset(o, 0, sizeof(*o));
	if (strlen(path) >= sizeof(o->path) || strlen(path) + strlen(suffix) + 16 >= sizeof(o->tmp)) {
		log_err("%s: path too long", path);
		return -ENAMETOOLONG;
	}
	if (lstat(path, &sb) == 0 && !S_ISREG(sb.st_mode)) {
		log_err("%s: not a regular file (%s): refusing to replace it", path,
			S_ISLNK(sb.st_mode) ? "a symbolic link" : S_ISDIR(sb.st_mode) ? "a directory"
			: "a device or a FIFO");
		return -EEXIST;
	}
	memcpy(o->path, path, strlen(path) + 1);
	memcpy(dir, path, strlen(path) + 1);
	snprintf(o->tmp, sizeof(o->tmp), "%s/.impactd-XXXXXX%s", dirname(dir), suffix);
	if ((fd = mkstemps(o->tmp, (int)strlen(suffix))) < 0) {
		err = errno;
		log_err("%s: cannot write: %s", path, strerror(err));
		return -err;
	}
	o->made = true;
	mask = umask(0);	/* the mode a plain create would give: 0666 less the umask */
	umask(mask);
	if (fchmod(fd, 0666 & ~mask) != 0 || (o->f = fdopen(fd, "w")) == NULL) {
		err = errno;
		log_err("%s: cannot write: %s", path, strerror(err));
		close(fd);
		unlink(o->tmp);
		return -err;
	}
	return 0;
}

void outfile_release(struct outfile *o)
{
	if (o->f)
		fclose(o->f);
	o->f = NULL;
}

int outfile_close(struct outfile *o, bool keep)
{
	int rc = 0, bad = 0;

	if (!o->made)
		return 0;
	if (o->f)
		bad = ferror(o->f) | (fclose(o->f) != 0);
	o->f = NULL;
	o->made = false;
	if (keep && bad) {
		rc = -EIO;
		log_err("%s: cannot write: %s", o->path, strerror(errno));
	} else if (keep && rename(o->tmp, o->path) != 0) {
		rc = -errno;
		log_err("%s: cannot write: %s", o->path, strerror(errno));
	}
	if (!keep || rc < 0)
		unlink(o->tmp);
	return rc;
}
