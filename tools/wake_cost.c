// wake_cost: what waking a blocked process costs the process that wakes it, on this machine,
// once a millisecond (as the plant's real-time thread wakes an event-waiting controller), by
// the kernel mechanism used, beside a plain system call and a waiter that spins.
//
//     cc -O2 -o wake_cost tools/wake_cost.c && ./wake_cost [--ticks N] [--no-fifo]
//
// For each mechanism and each place of the waiter (on the other CPU, on the waker's CPU, where
// the scheduler puts it) a child process blocks on the mechanism; the waker, at SCHED_FIFO 80
// on the last CPU (unless --no-fifo, or when the system refuses it, which it says), sleeps to
// an absolute 1 ms deadline, stamps the time in shared memory, wakes the child and stamps the
// time again. Printed, one markdown row each: the waker's cost (the second stamp minus the
// first) and the wake latency (the child's clock reading after it woke minus the first stamp),
// p50 / p99 / max in microseconds, and how many wakes the child saw of the N ticks (default
// 3000; read one period after the last wake). A mechanism that woke nobody shows 0 of N.
//
// Mechanisms:
//   spin      the child spins on the shared stamp: no system call, no wake-up (a polling peer)
//   futex     a shared futex word, the child in FUTEX_WAIT, the waker's FUTEX_WAKE
//   eventfd   the child in read(2) on an eventfd, the waker's write(2)
//   dgram     a unix datagram socket pair, the child in recv(2), the waker's send(2): the
//             mechanism of iceoryx2's events on `ipc::Service`
//   dgram-poll  the same, the child blocked in poll(2) first
// Baselines, no child: `getrusage` (RUSAGE_THREAD, a cheap system call) and `futex-idle`
// (FUTEX_WAKE with nobody waiting).
//
// docs/performance.md ("Session 15: what a wake-up costs on this machine") has the figures of
// the 2-vCPU VM of issue 13 and what they mean for the plant path's goal.
#define _GNU_SOURCE
#include <linux/futex.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define MAX_TICKS 1000000

enum mech { SPIN, FUTEX, EVENTFD, DGRAM, DGRAM_POLL, GETRUSAGE, FUTEX_IDLE };
static const char *const MECH_NAMES[] = {"spin",  "futex",     "eventfd",   "dgram",
                                         "dgram-poll", "getrusage", "futex-idle"};

struct shared {
  _Atomic uint32_t seq;
  _Atomic int64_t stamp_ns;
  _Atomic int stop;
  _Atomic int seen;
  int64_t latency_ns[MAX_TICKS];
};

static int64_t now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

// Pins the calling process to `cpu`, or lets it run on every CPU for -1.
static void pin(int cpu) {
  cpu_set_t s;
  CPU_ZERO(&s);
  if (cpu >= 0) {
    CPU_SET(cpu, &s);
  } else {
    for (int c = 0; c < CPU_SETSIZE; c++) CPU_SET(c, &s);
  }
  if (sched_setaffinity(0, sizeof s, &s) != 0) perror("wake_cost: sched_setaffinity");
}

static int by_value(const void *a, const void *b) {
  int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
  return (x > y) - (x < y);
}

// "p50 / p99 / max" of the n values (sorted in place), microseconds.
static void quantiles(char *out, size_t len, int64_t *v, int n) {
  if (n == 0) {
    snprintf(out, len, "-");
    return;
  }
  qsort(v, n, sizeof *v, by_value);
  snprintf(out, len, "%.2f / %.2f / %.1f", v[n / 2] / 1e3, v[(int)(n * 0.99)] / 1e3,
           v[n - 1] / 1e3);
}

// The child: block on the mechanism, stamp each wake, until told to stop.
static void waiter(struct shared *sh, enum mech m, int sock, int efd) {
  char buf[16];
  uint64_t count;
  uint32_t last = 0;
  while (!atomic_load(&sh->stop)) {
    if (m == DGRAM) {
      if (recv(sock, buf, sizeof buf, 0) < 0) continue;
    } else if (m == DGRAM_POLL) {
      struct pollfd p = {.fd = sock, .events = POLLIN};
      if (poll(&p, 1, -1) < 0 || recv(sock, buf, sizeof buf, MSG_DONTWAIT) < 0) continue;
    } else if (m == EVENTFD) {
      if (read(efd, &count, sizeof count) < 0) continue;
    } else if (m == FUTEX) {
      while (atomic_load(&sh->seq) == last && !atomic_load(&sh->stop))
        syscall(SYS_futex, &sh->seq, FUTEX_WAIT, last, NULL, NULL, 0);
    } else {
      while (atomic_load(&sh->seq) == last && !atomic_load(&sh->stop)) {
      }
    }
    int64_t t = now_ns();
    last = atomic_load(&sh->seq);
    if (atomic_load(&sh->stop)) break;
    int i = atomic_fetch_add(&sh->seen, 1);
    if (i < MAX_TICKS) sh->latency_ns[i] = t - atomic_load(&sh->stamp_ns);
  }
  _exit(0);
}

static void wake(struct shared *sh, enum mech m, int sock, int efd) {
  static const char one = 1;
  static const uint64_t inc = 1;
  if (m == DGRAM || m == DGRAM_POLL) {
    if (send(sock, &one, 1, MSG_DONTWAIT) < 0) perror("wake_cost: send");
  } else if (m == EVENTFD) {
    if (write(efd, &inc, sizeof inc) < 0) perror("wake_cost: write");
  } else if (m == FUTEX || m == FUTEX_IDLE) {
    syscall(SYS_futex, &sh->seq, FUTEX_WAKE, 1, NULL, NULL, 0);
  } else if (m == GETRUSAGE) {
    struct rusage r;
    getrusage(RUSAGE_THREAD, &r);
  }
}

// One row: the mechanism with the waiter on `waiter_cpu` (-1: unpinned; -2: no waiter).
static void row(enum mech m, int waiter_cpu, const char *place, int ticks, int64_t *cost) {
  struct shared *sh =
      mmap(NULL, sizeof *sh, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  int sv[2];
  if (sh == MAP_FAILED || socketpair(AF_UNIX, SOCK_DGRAM, 0, sv) != 0) {
    perror("wake_cost: set-up");
    exit(1);
  }
  int efd = eventfd(0, 0);
  int ready[2];
  if (pipe(ready) != 0) {
    perror("wake_cost: pipe");
    exit(1);
  }
  pid_t child = -1;
  if (waiter_cpu != -2) {
    child = fork();
    if (child == 0) {
      // The child inherits the waker's CPU and priority: it waits as a controller would.
      struct sched_param normal = {.sched_priority = 0};
      sched_setscheduler(0, SCHED_OTHER, &normal);
      pin(waiter_cpu);
      if (write(ready[1], "r", 1) != 1) _exit(1);
      waiter(sh, m, sv[1], efd);
    }
    char r;
    if (read(ready[0], &r, 1) != 1) {
      fprintf(stderr, "wake_cost: the waiting child did not start\n");
      exit(1);
    }
  }
  // The first deadline is 10 ms after the child said it is about to block.
  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  next.tv_nsec += 10000000;
  if (next.tv_nsec >= 1000000000) {
    next.tv_nsec -= 1000000000;
    next.tv_sec += 1;
  }
  for (int i = 0; i < ticks; i++) {
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
    int64_t t0 = now_ns();
    atomic_store(&sh->stamp_ns, t0);
    atomic_fetch_add(&sh->seq, 1);
    wake(sh, m, sv[0], efd);
    cost[i] = now_ns() - t0;
    next.tv_nsec += 1000000;
    if (next.tv_nsec >= 1000000000) {
      next.tv_nsec -= 1000000000;
      next.tv_sec += 1;
    }
  }
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);  // one period for the last
  int seen = atomic_load(&sh->seen);
  atomic_store(&sh->stop, 1);
  if (child > 0) {
    kill(child, SIGKILL);
    waitpid(child, NULL, 0);
  }
  char c[64], l[64];
  quantiles(c, sizeof c, cost, ticks);
  if (seen > MAX_TICKS) seen = MAX_TICKS;
  quantiles(l, sizeof l, sh->latency_ns, seen);
  printf("| %s | %s | %s | %s | %d of %d |\n", MECH_NAMES[m], place, c, l,
         child > 0 ? seen : 0, ticks);
  fflush(stdout);
  close(sv[0]);
  close(sv[1]);
  close(efd);
  close(ready[0]);
  close(ready[1]);
  munmap(sh, sizeof *sh);
}

int main(int argc, char **argv) {
  int ticks = 3000, fifo = 1;
  for (int i = 1; i < argc; i++) {
    if (!strcmp(argv[i], "--ticks") && i + 1 < argc) {
      ticks = atoi(argv[++i]);
    } else if (!strcmp(argv[i], "--no-fifo")) {
      fifo = 0;
    } else {
      fprintf(stderr, "usage: %s [--ticks N] [--no-fifo]\nunknown argument: %s\n", argv[0],
              argv[i]);
      return 2;
    }
  }
  if (ticks < 1 || ticks > MAX_TICKS) {
    fprintf(stderr, "wake_cost: --ticks must be 1 to %d, got %d\n", MAX_TICKS, ticks);
    return 2;
  }
  int cpus = (int)sysconf(_SC_NPROCESSORS_ONLN);
  int waker_cpu = cpus - 1;
  pin(waker_cpu);
  const char *prio = "normal priority (--no-fifo)";
  if (fifo) {
    struct sched_param p = {.sched_priority = 80};
    prio = sched_setscheduler(0, SCHED_FIFO, &p) == 0
               ? "SCHED_FIFO 80"
               : "normal priority (SCHED_FIFO refused)";
  }
  int64_t *cost = calloc(ticks, sizeof *cost);
  if (!cost) return 1;
  printf("waker on CPU %d of %d, %s, one wake every 1 ms, %d ticks a row\n\n", waker_cpu, cpus,
         prio, ticks);
  printf("| mechanism | waiter | waker's cost p50 / p99 / max, us | wake latency p50 / p99 / "
         "max, us | wakes seen |\n|---|---|---|---|---|\n");
  row(GETRUSAGE, -2, "none", ticks, cost);
  row(FUTEX_IDLE, -2, "none", ticks, cost);
  if (cpus > 1) row(SPIN, 0, "other CPU", ticks, cost);
  for (enum mech m = FUTEX; m <= DGRAM_POLL; m++) {
    if (cpus > 1) row(m, 0, "other CPU", ticks, cost);
    row(m, waker_cpu, "same CPU", ticks, cost);
    row(m, -1, "unpinned", ticks, cost);
  }
  return 0;
}
