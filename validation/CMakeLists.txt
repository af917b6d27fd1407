# validation programs (see README)
