#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <fcntl.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

#include "python_host.h"

/*
 * A folder's path as the wrappers can take it.  pythonfmu (FMI 2.0) and pythonfmu3 (FMI 3.0) both
 * turn every "%20" in the resources folder's path into a space, and Python makes sys.path and the
 * slave's "resources" with PyUnicode_FromString, which fails on a path that is not UTF-8: such a
 * folder then holds no script for them (pythonfmu: a crash; pythonfmu3: "Unable to find class").
 * Those paths are given as /proc/self/fd/<n> of the folder instead, opened once per folder and kept
 * open for the life of the process (Python keeps the path in sys.path and in the modules' __file__).
 * Shared by resource_location.c (FMI 2.0) and fmi3_shim.c.
 */

/* Strict UTF-8 as Python decodes it (no overlong forms, no surrogates, at most U+10FFFF). */
static int valid_utf8(const char *text)
{
    const unsigned char *s = (const unsigned char *)text;
    while (*s) {
        unsigned c = *s;
        int extra;
        unsigned min;
        if (c < 0x80) {
            ++s;
            continue;
        } else if ((c & 0xE0) == 0xC0) {
            extra = 1, min = 0x80, c &= 0x1F;
        } else if ((c & 0xF0) == 0xE0) {
            extra = 2, min = 0x800, c &= 0x0F;
        } else if ((c & 0xF8) == 0xF0) {
            extra = 3, min = 0x10000, c &= 0x07;
        } else {
            return 0;
        }
        for (int i = 1; i <= extra; ++i) {
            if ((s[i] & 0xC0) != 0x80) {
                return 0;
            }
            c = (c << 6) | (s[i] & 0x3F);
        }
        if (c < min || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF)) {
            return 0;
        }
        s += extra + 1;
    }
    return 1;
}

static pthread_mutex_t alias_lock = PTHREAD_MUTEX_INITIALIZER;

/* /proc/self/fd/<n> of dir, the descriptor opened once per folder and never closed. */
static int folder_alias(const char *dir, char *alias, size_t size, const char *call, char *why, size_t why_size)
{
    static struct {
        dev_t dev;
        ino_t ino;
        int fd;
    } known[64];
    static int n_known = 0;
    struct stat st;
    if (stat(dir, &st) != 0) {
        snprintf(why, why_size, "%s: cannot stat %s", call, dir);
        return 0;
    }
    int fd = -1;
    pthread_mutex_lock(&alias_lock);
    for (int i = 0; i < n_known; ++i) {
        if (known[i].dev == st.st_dev && known[i].ino == st.st_ino) {
            fd = known[i].fd;
        }
    }
    if (fd < 0 && n_known < (int)(sizeof known / sizeof known[0])) {
        fd = open(dir, O_PATH | O_DIRECTORY | O_CLOEXEC);
        if (fd >= 0) {
            known[n_known].dev = st.st_dev;
            known[n_known].ino = st.st_ino;
            known[n_known].fd = fd;
            ++n_known;
        }
    }
    int full = n_known == (int)(sizeof known / sizeof known[0]);
    pthread_mutex_unlock(&alias_lock);
    if (fd < 0) {
        snprintf(why, why_size, "%s: cannot open the resources folder %s%s", call, dir,
                 full ? " (the shim keeps at most 64 such folders open per process)" : "");
        return 0;
    }
    snprintf(alias, size, "/proc/self/fd/%d", fd);
    struct stat alias_st;
    if (stat(alias, &alias_st) != 0 || !S_ISDIR(alias_st.st_mode)) {
        snprintf(why, why_size, "%s: the resources folder's path %s cannot be passed to the wrapper "
                                "(it has \"%%20\" in it, or is not UTF-8) and /proc is not mounted", call, dir);
        return 0;
    }
    return 1;
}


int path_for_wrapper(const char *dir, char *out, size_t size, const char *call, char *why, size_t why_size)
{
    if (strstr(dir, "%20") == NULL && valid_utf8(dir)) {
        if (snprintf(out, size, "%s", dir) >= (int)size) {
            snprintf(why, why_size, "%s: the resources folder's path is too long", call);
            return 0;
        }
        return 1;
    }
    return folder_alias(dir, out, size, call, why, why_size);
}
