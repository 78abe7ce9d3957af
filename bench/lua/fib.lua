-- Recursive fib(30): the same program as bench_lang's BM_Fib30 (bench/bench_lang.cpp).
local function fib(n)
  if n < 2 then return n end
  return fib(n - 1) + fib(n - 2)
end
print(fib(30))
