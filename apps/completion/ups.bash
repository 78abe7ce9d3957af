# bash completion for upsrun, upscal and upsboard (installed as
# share/bash-completion/completions/upsrun, with upscal and upsboard linked to it).
_ups_complete() {
  local cur prev words cword
  if declare -F _init_completion >/dev/null; then
    _init_completion || return
  else
    cur=${COMP_WORDS[COMP_CWORD]}; prev=${COMP_WORDS[COMP_CWORD-1]}
  fi
  local prog=${COMP_WORDS[0]##*/} opts
  case $prog in
    upsrun)
      opts="--robot --driver --input --loopback --realtime --time-scale --stop-after --trace --plan-json --check
            --check-horizon --memory-limit --disasm --describe-robot --no-progress --virtual-time --serve --positions --plot
            --feedforward --package --servo-report --servo-trace --version --help"
      case $prev in
        --robot) COMPREPLY=($(compgen -f -X '!*.toml' -- "$cur") $(compgen -d -- "$cur")); return ;;
        --driver) COMPREPLY=($(compgen -W "emulator ideal net:127.0.0.1:" -- "$cur")); return ;;
        --trace|--positions|--servo-report|--servo-trace) COMPREPLY=($(compgen -f -- "$cur")); return ;;
        --feedforward) COMPREPLY=($(compgen -W "off paper full" -- "$cur")); return ;;
        --plan-json) COMPREPLY=($(compgen -W "-" -- "$cur") $(compgen -f -- "$cur")); return ;;
        --plot) COMPREPLY=($(compgen -f -X '!*.@(svg|png)' -- "$cur") $(compgen -d -- "$cur")); return ;;
        --input|--time-scale|--stop-after|--check-horizon|--memory-limit|--serve|--package) return ;;
      esac ;;
    upscal)
      opts="-o --output --algorithm --check --version --help"
      case $prev in
        --algorithm) COMPREPLY=($(compgen -W "LD_SLSQP LN_BOBYQA" -- "$cur")); return ;;
        -o|--output) COMPREPLY=($(compgen -f -- "$cur")); return ;;
      esac ;;
    upsboard)
      opts="--robot --package --servo-report --port --idle --takeover --loopback --time-scale --watchdog --version --help"
      case $prev in
        --robot) COMPREPLY=($(compgen -f -X '!*.toml' -- "$cur") $(compgen -d -- "$cur")); return ;;
        --servo-report) COMPREPLY=($(compgen -f -- "$cur")); return ;;
        --port|--idle|--takeover|--package|--time-scale|--watchdog) return ;;
      esac ;;
  esac
  if [[ $cur == -* ]]; then
    COMPREPLY=($(compgen -W "$opts" -- "$cur"))
  elif [ "$prog" = upsrun ]; then
    COMPREPLY=($(compgen -f -X '!*.ups' -- "$cur") $(compgen -d -- "$cur"))
  elif [ "$prog" = upscal ]; then
    COMPREPLY=($(compgen -f -X '!*.toml' -- "$cur") $(compgen -d -- "$cur"))
  fi
}
complete -F _ups_complete upsrun upscal upsboard
